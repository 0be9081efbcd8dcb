"""``DIR/results.csv``: one row per finished design, appended as each one finishes.

Each row is written with one ``write`` on a file opened for appending, then flushed and
fsynced: an interrupt leaves at most a last line without its newline, which
:meth:`ResultsTable.read` drops (that design runs again on resume). The header is written
whole (atomically) when the file is created. Columns: ``id``, the parameters, the metrics
(objectives, then constrained metrics), ``feasible``, ``status`` (ok, error, unstable,
skipped), ``error``, ``warnings`` (a count), ``wall_s``. Numbers are written with ``repr``,
so a value read back is the value computed.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any

from magbots.errors import InputError
from magbots.io import atomic_write_text

STATUS_COLUMNS = ("feasible", "status", "error", "warnings", "wall_s")
DONE = ("ok", "error", "unstable", "skipped")


def columns_for(parameters: list[str], metrics: list[str]) -> list[str]:
    return ["id", *parameters, *metrics, *STATUS_COLUMNS]


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


def _value(text: str) -> Any:
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


class ResultsTable:
    def __init__(self, path: str | Path, columns: list[str]):
        self.path = Path(path)
        self.columns = list(columns)

    def read(self) -> list[dict[str, Any]]:
        """The finished rows (none if the file is missing). A file with other columns is
        another study's: refuse it rather than mix them."""
        if not self.path.exists():
            return []
        text = self.path.read_text(encoding="utf-8")
        if text and not text.endswith("\n"):  # an interrupted last write
            text = text[: text.rfind("\n") + 1]
            with self.path.open("r+", encoding="utf-8") as f:
                f.truncate(len(text.encode("utf-8")))
        rows = list(csv.reader(io.StringIO(text)))
        if not rows:
            return []
        if rows[0] != self.columns:
            raise InputError(
                "--out",
                str(self.path.parent),
                f"a folder whose results.csv has this study's columns ({', '.join(self.columns)}); it has "
                f"{', '.join(rows[0])}: use another --out",
            )
        return [
            {k: _value(v) for k, v in zip(self.columns, r, strict=True)}
            for r in rows[1:]
            if len(r) == len(self.columns)
        ]

    def ensure_header(self) -> None:
        if not self.path.exists() or self.path.stat().st_size == 0:
            buf = io.StringIO()
            csv.writer(buf, lineterminator="\n").writerow(self.columns)
            atomic_write_text(self.path, buf.getvalue())

    def append(self, row: dict[str, Any]) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow([_text(row.get(c)) for c in self.columns])
        data = buf.getvalue().encode("utf-8")
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:
            os.write(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)


def normalized(row: dict[str, Any], columns: list[str]) -> dict[str, Any]:
    """A row as it reads back from the file (for comparing a run with a resumed one)."""
    return {c: _value(_text(row.get(c))) for c in columns}
