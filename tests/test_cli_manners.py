"""Command-line manners: a reader that leaves early (``| head``) ends the run quietly,
``--version`` prints the version, and the documented exit codes are the ones returned."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from magbots.cli import EXIT_BAD_INPUT, EXIT_BROKEN_PIPE, main
from magbots.version import pyproject_version, version

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def test_output_into_a_closed_pipe_ends_quietly():
    """`magbots scenes --json | head -1`: no BrokenPipeError traceback, the SIGPIPE code."""
    reader = subprocess.Popen(["head", "-c", "1"], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL)
    writer = subprocess.run(
        [sys.executable, "-m", "magbots", "scenes", "--json"],
        stdout=reader.stdin,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        timeout=120,
    )
    reader.stdin.close()
    reader.wait(timeout=30)
    assert "Traceback" not in writer.stderr and "BrokenPipe" not in writer.stderr, writer.stderr
    assert writer.returncode in (0, EXIT_BROKEN_PIPE)  # 0 only if all fit in the pipe first


def test_broken_pipe_is_caught_in_process(monkeypatch, capsys):
    """The handler itself: a stdout whose reader left gives EXIT_BROKEN_PIPE, no exception."""

    class Gone:
        def write(self, _text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self):
            raise ValueError("no descriptor")

    monkeypatch.setattr(sys, "stdout", Gone())
    assert main(["scenes", "--json"]) == EXIT_BROKEN_PIPE


def test_version(capsys):
    try:
        main(["--version"])
    except SystemExit as e:
        assert e.code == 0
    out = capsys.readouterr().out.strip()
    assert re.fullmatch(r"magbots \S+", out)
    assert out == f"magbots {version()}"
    # the source tree's number is the installed one (one version, in pyproject.toml)
    assert version() == pyproject_version(ROOT / "pyproject.toml")


def test_pyproject_fallback(tmp_path):
    p = tmp_path / "pyproject.toml"
    p.write_text('[project]\nname = "magbots"\nversion = "9.8.7"\n')
    assert pyproject_version(p) == "9.8.7"
    assert pyproject_version(tmp_path / "missing.toml") is None
    p.write_text("not = [toml")
    assert pyproject_version(p) is None


def test_exit_codes_are_documented_in_the_readme(capsys):
    """The README names every exit code in one line and links the table in docs/cli.md."""
    readme = (ROOT / "README.md").read_text()
    line = readme[readme.index("Exit codes:"):].split("(")[0]
    for code in ("0", "1", "2", "130", "141"):
        assert re.search(rf"\b{code}\b", line), f"exit code {code} not in the README's line"
    assert "docs/cli.md#exit-codes" in readme
    section = (ROOT / "docs" / "cli.md").read_text().split("## Exit codes", 1)[1]
    for code in ("0", "1", "2", "130", "141"):
        assert re.search(rf"\|\s*`{code}`\s*\|", section), f"exit code {code} not in docs/cli.md"
    assert main(["static", "no-such-scene", "--field-mt", "1"]) == EXIT_BAD_INPUT
    assert "unknown scene" in capsys.readouterr().err
