"""CLI subcommands, one module each. A module defines:

    NAME: str                      # the subcommand ("static", "crawl", ...)
    HELP: str                      # one line for `magbots --help`
    def add_arguments(parser: argparse.ArgumentParser) -> None
    def run(args: argparse.Namespace) -> int   # exit status

``magbots.cli`` discovers every module here. Raise ``magbots.errors.MagbotsError`` (or
``InputError``) for bad input: the CLI prints it as one line and exits with status 2.
"""
