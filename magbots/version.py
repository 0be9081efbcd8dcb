"""The package's version: the installed distribution's, else the source tree's pyproject.toml."""

from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

PYPROJECT = Path(__file__).resolve().parent.parent / "pyproject.toml"


def version() -> str:
    """``importlib.metadata.version("magbots")``; a source checkout that is not installed
    reads ``[project] version`` from its pyproject.toml; "unknown" when neither exists."""
    try:
        return importlib.metadata.version("magbots")
    except importlib.metadata.PackageNotFoundError:
        return pyproject_version(PYPROJECT) or "unknown"


def pyproject_version(path: Path) -> str | None:
    """The ``version`` of the ``[project]`` table of a pyproject.toml, or None."""
    try:
        import tomllib

        with path.open("rb") as f:
            value = tomllib.load(f).get("project", {}).get("version")
    except (OSError, ValueError):
        return None
    return value if isinstance(value, str) and re.fullmatch(r"[0-9A-Za-z.+!_-]+", value) else None
