import sys

from magbots.cli import main

sys.exit(main())
