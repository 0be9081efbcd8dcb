"""The ``magbots`` command line: every module in ``magbots.commands`` is a subcommand."""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

import magbots.commands as commands_pkg
from magbots.errors import MagbotsError
from magbots.version import version

#: Exit codes (README "Exit codes"): the last two are the shell's conventions.
EXIT_OK, EXIT_INCOMPLETE, EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 0, 1, 2, 130, 141


def _command_modules() -> list:
    mods = []
    for info in sorted(pkgutil.iter_modules(commands_pkg.__path__), key=lambda i: i.name):
        if not info.name.startswith("_"):
            mods.append(importlib.import_module(f"magbots.commands.{info.name}"))
    return mods


class _OneLineParser(argparse.ArgumentParser):
    """Bad arguments give one line naming what is wrong and what is allowed (no usage dump)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def make_parser() -> tuple[argparse.ArgumentParser, dict]:
    parser = _OneLineParser(prog="magbots", description="Simulate magnetic soft robots (MuJoCo).")
    parser.add_argument("--version", action="version", version=f"magbots {version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_OneLineParser)
    handlers = {}
    for mod in _command_modules():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        handlers[mod.NAME] = mod.run
    return parser, handlers


def main(argv: list[str] | None = None) -> int:
    parser, handlers = make_parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return 2
    try:
        code = int(handlers[args.command](args) or 0)
        sys.stdout.flush()  # inside the try: a reader that left shows here, not at exit
        return code
    except MagbotsError as e:
        print(f"magbots {args.command}: error: {e}", file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError) as e:
        print(f"magbots {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"magbots {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return _quiet_broken_pipe()


def _quiet_broken_pipe() -> int:
    """The reader of stdout left (``magbots scenes --json | head``): end quietly, as Unix
    tools do, without a traceback at exit when Python flushes stdout again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
