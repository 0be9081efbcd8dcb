"""Argument types and output helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from magbots.errors import InputError
from magbots.presets import PRESETS

#: The largest field any command accepts: the paper's coils stay under 200 mT; beyond 1 T
#: the small-field hard-magnet model (rigid remanent magnetization) no longer holds.
MAX_FIELD_MT = 1000.0


def field_mT(text: str) -> float:
    """argparse type: a finite field in mT within +/- MAX_FIELD_MT."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"field {text!r} is not a number; allowed: a finite value in mT "
            f"within +/-{MAX_FIELD_MT:g}"
        ) from None
    if not math.isfinite(value) or abs(value) > MAX_FIELD_MT:
        raise argparse.ArgumentTypeError(
            f"field {value!r} mT is invalid; allowed: a finite value within +/-{MAX_FIELD_MT:g} mT"
        )
    return value


def _checked_number(text: str, cast: type, ok, allowed: str):
    try:
        value = cast(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; allowed: {allowed}") from None
    if not ok(value):
        raise argparse.ArgumentTypeError(f"{value!r} is invalid; allowed: {allowed}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _checked_number(text, int, lambda v: v >= 1, "an integer >= 1")


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _checked_number(text, float, lambda v: math.isfinite(v) and v > 0, "a finite number > 0")


def check_output_path(path: str | None, argument: str = "-o") -> None:
    """Fail before any work if an output file could not be written (its folder is missing
    or not a folder); the write itself stays atomic (magbots.io)."""
    if not path:
        return
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise InputError(argument, path, f"a file in an existing folder ({str(parent)!r} is not one)")
    if not os.access(parent, os.W_OK):
        raise InputError(argument, path, f"a file in a writable folder ({str(parent)!r} is not writable)")


def add_preset(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default=None,
        help="solver preset (default: the scene's own)",
    )


def add_joints(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--joints",
        default=None,
        metavar="MODEL",
        help='joint model: "fe" (assets/joints.toml, derived from the FE reference), "fitted" '
        "(assets/joints-fitted.toml, fitted to the paper) or a joints .toml path (default: the "
        "scene's own: fe, or fitted for the crawlers)",
    )


def emit(obj: dict[str, Any], as_json: bool, human: str | None = None) -> None:
    """Print a result: JSON (stable keys, a contract) or a human summary."""
    if as_json:
        json.dump(obj, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print(human if human is not None else json.dumps(obj, indent=2, allow_nan=False))
