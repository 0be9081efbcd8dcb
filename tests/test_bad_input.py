"""Bad input to every CLI command: a non-zero exit, exactly one clear error line on stderr,
no traceback, and no partial output file left behind.

The CLI runs in-process (``magbots.cli.main(argv)`` with capsys) for speed, plus one real
subprocess. Every case is chosen so that it fails before any long simulation would start.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from magbots.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse exits
        rc = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    out, err = capsys.readouterr()
    return int(rc), out, err


def _assert_one_line_error(rc: int, out: str, err: str, argv: list[str]) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc != 0, f"{argv}: exit status 0; stderr {err!r}"
    assert "Traceback" not in err and "Traceback" not in out, f"{argv}: traceback:\n{err}"
    assert len(lines) == 1, f"{argv}: expected one error line, got {len(lines)}:\n{err}"
    assert "error" in lines[0].lower(), f"{argv}: {lines[0]!r}"


def _assert_nothing_written(folder: Path, before: set[str], argv: list[str]) -> None:
    after = {p.name for p in folder.iterdir()}
    assert after == before, f"{argv}: left files behind: {sorted(after - before)}"


def _check(argv: list[str], capsys, tmp_path: Path) -> str:
    before = {p.name for p in tmp_path.iterdir()}
    rc, out, err = _run(argv, capsys)
    _assert_one_line_error(rc, out, err, argv)
    _assert_nothing_written(tmp_path, before, argv)
    return err


# ----------------------------------------------------------------------------- per-command cases

BAD_NUMBERS = ["abc", "nan", "inf", "-inf", "1e400", ""]


#: An output folder that cannot exist: its parent is a regular file (made by the test), so a
#: command that creates missing folders cannot make it either.
NOT_A_FOLDER = "not-a-folder"


def _cases(tmp: str) -> list[list[str]]:
    missing = f"{tmp}/{NOT_A_FOLDER}/sub"
    cases: list[list[str]] = [
        # top level
        ["no-such-command"],
        # scenes
        ["scenes", "--bogus"],
        ["scenes", "extra-positional"],
        # static
        ["static", "eight-cell"],  # missing --field-mt
        ["static", "no-such-scene", "--field-mt", "1"],
        ["static", "eight-cell", "--field-mt", "5000"],
        ["static", "eight-cell", "--field-mt", "1", "--preset", "turbo"],
        ["static", f"{tmp}/absent.toml", "--field-mt", "1"],
        # sweep
        ["sweep", "eight-cell", "--from-mt", "0", "--to-mt", "1", "--steps", "0"],
        ["sweep", "eight-cell", "--from-mt", "0", "--to-mt", "1", "--steps", "-3"],
        ["sweep", "eight-cell", "--from-mt", "0", "--to-mt", "1", "--steps", "2.5"],
        ["sweep", "eight-cell", "--from-mt", "0", "--to-mt", "9999", "--steps", "2"],
        [
            "sweep",
            "no-such-scene",
            "--from-mt",
            "0",
            "--to-mt",
            "1",
            "--steps",
            "2",
            "--csv",
            f"{tmp}/out.csv",
        ],
        [
            "sweep",
            "eight-cell",
            "--from-mt",
            "0",
            "--to-mt",
            "1",
            "--steps",
            "2",
            "--csv",
            f"{missing}/out.csv",
        ],
        # export
        ["export", "eight-cell"],  # missing -o
        ["export", "no-such-scene", "-o", f"{tmp}/out.xml"],
        ["export", "eight-cell", "-o", f"{missing}/out.xml"],
        ["export", "eight-cell", "-o", f"{tmp}/out.xml", "--preset", "0"],
        # theory
        ["theory", "--preset", "turbo"],
        ["theory", "--csv", f"{missing}/t.csv"],
        ["theory", "--plot", f"{missing}/t.png"],
        # demo
        ["demo", "-o", f"{missing}/d.mp4"],
        ["demo", "--frames", "0", "-o", f"{tmp}/d.mp4"],
        ["demo", "--frames", "abc", "-o", f"{tmp}/d.mp4"],
        # bench
        ["bench"],
        ["bench", "everything"],
        ["bench", "accuracy", "--plot", f"{tmp}/plot.txt"],
        ["bench", "accuracy", "--plot", f"{missing}/plot.png"],
        ["bench", "elastica", "--plot", f"{tmp}/plot.png"],
        ["bench", "speed", "--plot", f"{tmp}/plot.txt"],
        ["bench", "accuracy", "--out", f"{missing}/a.json"],
        ["bench", "speed", "--scene", "eight-cell"],
        # stiffness (2D scenes; issue 10)
        ["stiffness", "ring-outside", "--field-mt", "-10", "--strain", "0.2"],
        ["stiffness", "ring-outside", "--field-mt", "-10", "--strain", "0"],
        ["stiffness", "ring-outside", "--field-mt", "-10", "--axis", "z"],
        ["stiffness", "eight-cell", "--field-mt", "5"],
    ]
    for bad in BAD_NUMBERS:
        cases.append(["static", "eight-cell", "--field-mt", bad])
        cases.append(["sweep", "eight-cell", "--from-mt", bad, "--to-mt", "1", "--steps", "2"])
        cases.append(["sweep", "eight-cell", "--from-mt", "0", "--to-mt", "1", "--steps", bad or "x"])
    return cases


def _optional_cases(tmp: str, commands: set[str]) -> list[list[str]]:
    missing = f"{tmp}/{NOT_A_FOLDER}/sub"
    out: list[list[str]] = []
    if "crawl" in commands:
        out += [
            ["crawl", "crawler", "--peak-mt", "nan", "--cycles", "1"],
            ["crawl", "crawler", "--peak-mt", "-5", "--cycles", "1"],
            ["crawl", "crawler", "--peak-mt", "5000", "--cycles", "1"],
            ["crawl", "crawler", "--peak-mt", "20", "--cycles", "0"],
            ["crawl", "crawler", "--peak-mt", "20", "--cycles", "two"],
            ["crawl", "crawler", "--peak-mt", "20", "--cycles", "1", "--frequency-hz", "0"],
            ["crawl", "crawler", "--peak-mt", "20", "--cycles", "1", "--frequency-hz", "inf"],
            ["crawl", "no-such-scene", "--peak-mt", "20", "--cycles", "1"],
            ["crawl", "crawler", "--cycles", "1"],
        ]
    if "swim" in commands:
        out += [
            ["swim", "frog-swimmer", "--cycles", "0"],
            ["swim", "frog-swimmer", "--cycles", "nan"],
            ["swim", "no-such-scene", "--cycles", "1"],
            ["swim", "frog-swimmer", "--cycles", "1", "--preset", "turbo"],
        ]
    if "video" in commands:
        out += [
            ["video", "crawler", "-o", f"{tmp}/v.mp4", "--fps", "0"],
            ["video", "crawler", "-o", f"{tmp}/v.mp4", "--fps", "abc"],
            ["video", "crawler", "-o", f"{tmp}/v.mp4", "--seconds", "-1"],
            ["video", "crawler", "-o", f"{tmp}/v.mp4", "--seconds", "nan"],
            ["video", "crawler", "-o", f"{tmp}/v.mp4", "--width", "0"],
            ["video", "no-such-scene", "-o", f"{tmp}/v.mp4"],
            ["video", "magbots/NoSuchEnv-v0", "-o", f"{tmp}/v.mp4"],
            ["video", "crawler", "-o", f"{missing}/v.mp4"],
            ["video", "crawler", "-o", f"{tmp}/v.mp4", "--width", "641"],
        ]
    if "reference" in commands:  # the FE reference (issue 9); bad input fails before any FE import
        out += [
            ["reference", "eight-cell"],
            ["reference", "no-such-scene", "--field-mt", "1"],
            ["reference", "eight-cell", "--field-mt", "nan"],
            ["reference", "eight-cell", "--field-mt", "1", "--refine", "0"],
            ["reference", "eight-cell", "--field-mt", "1", "--plane", "3d"],
            ["reference", "eight-cell", "--field-mt", "1", "--out", f"{missing}/r.json"],
        ]
    if "profiles" in commands:
        out += [
            ["profiles", "-o", f"{missing}/p.png"],
            ["profiles", "-o", f"{tmp}/p.png", "--cycles", "0"],
            ["profiles", "-o", f"{tmp}/p.png", "--cycles", "abc"],
        ]
    study = str(ROOT / "studies" / "crawler.toml")
    if "study" in commands:
        out += [
            ["study", f"{tmp}/no-such-study.toml"],
            ["study", study, "--backend", "spark"],
            ["study", study, "--max-evals", "0"],
            ["study", study, "--out", f"{missing}/s"],
            ["study", study, "--address", "auto"],  # an address is for --backend ray
        ]
    if "view" in commands:
        out += [
            ["view", "no-such-scene"],
            ["view", "crawler", "--field-mt", "nan"],
            ["view", "crawler", "--field-mt", "500"],  # beyond the scene's 200 mT coil limit
        ]
    return out



def _commands() -> set[str]:
    from magbots.cli import make_parser

    _, handlers = make_parser()
    return set(handlers)


def test_required_commands_exist():
    assert {"scenes", "static", "sweep", "export", "theory", "demo", "bench"} <= _commands()


def test_every_command_rejects_bad_arguments(capsys, tmp_path):
    (tmp_path / NOT_A_FOLDER).write_text("a file, not a folder")
    tmp = str(tmp_path)
    failures = []
    for argv in _cases(tmp) + _optional_cases(tmp, _commands()):
        try:
            _check(argv, capsys, tmp_path)
        except AssertionError as e:
            failures.append(str(e).splitlines()[0])
    assert not failures, "\n".join(failures)


def test_every_command_has_a_bad_input_case():
    """A command added later must get cases here (this fails until it does)."""
    covered = {argv[0] for argv in _cases("/tmp") + _optional_cases("/tmp", _commands())}
    assert _commands() <= covered, sorted(_commands() - covered)


# ----------------------------------------------------------------------------- malformed scene files

GOOD_SCENE = """
[structure]
cells = 3
joints = "A"
sides = "+"
[effects]
names = ["magnetic-torque"]
"""

MALFORMED = {
    "syntax": "[structure\ncells = 3\n",
    "unterminated-string": '[structure]\njoints = "A\n',
    "binary": "\x00\x01\x02 not toml at all \xff",
    "empty": "",
    "cells-wrong-type": GOOD_SCENE.replace("cells = 3", 'cells = "three"'),
    "cells-zero": GOOD_SCENE.replace("cells = 3", "cells = 0"),
    "cells-float": GOOD_SCENE.replace("cells = 3", "cells = 2.5"),
    "cells-bool": GOOD_SCENE.replace("cells = 3", "cells = true"),
    "unknown-key": GOOD_SCENE + '[arena]\nsuport = "free"\n',
    "unknown-table": GOOD_SCENE + "[physics]\nfoo = 1\n",
    "unknown-joint": GOOD_SCENE.replace('joints = "A"', 'joints = "A-X"'),
    "joint-count": GOOD_SCENE.replace('joints = "A"', 'joints = "A-A-A-A"'),
    "side-count": GOOD_SCENE.replace('sides = "+"', 'sides = "+/-/+/-"'),
    "bad-magnetization": GOOD_SCENE.replace('sides = "+"', 'sides = "+"\nmagnetization = ["+x", "up", "-x"]'),
    "nan-length": GOOD_SCENE + "[structure.cell]\nlength_mm = nan\n",
    "inf-length": GOOD_SCENE + "[structure.cell]\nlength_mm = inf\n",
    "negative-thickness": GOOD_SCENE + "[structure.film]\nthickness_mm = -0.3\n",
    "unknown-material": GOOD_SCENE + '[structure.cell]\nmaterial = "unobtainium"\n',
    "unknown-effect": GOOD_SCENE.replace('["magnetic-torque"]', '["magnetic-torque", "lasers"]'),
    "no-magnetic-torque": GOOD_SCENE.replace('["magnetic-torque"]', '["gravity"]'),
    "effects-not-list": GOOD_SCENE.replace('names = ["magnetic-torque"]', 'names = "magnetic-torque"'),
    "bad-support": GOOD_SCENE + '[arena]\nsupport = "floating"\n',
    "friction-negative": GOOD_SCENE + "[arena]\nsubstrate_friction = -1.0\n",
    "bad-axes": GOOD_SCENE + '[field]\naxes = ["y"]\n',
    "coil-limit-nan": GOOD_SCENE + "[field]\ncoil_limit_mT = nan\n",
    "bad-preset": GOOD_SCENE + '[solver]\npreset = "turbo"\n',
    "structure-not-table": "structure = 3\n",
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_scene_files(name, capsys, tmp_path):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    path = scenes / f"{name}.toml"
    if name == "binary":
        path.write_bytes(MALFORMED[name].encode("latin-1"))
    else:
        path.write_text(MALFORMED[name])
    for argv in (
        ["static", str(path), "--field-mt", "1"],
        ["export", str(path), "-o", str(tmp_path / "out.xml")],
        [
            "sweep",
            str(path),
            "--from-mt",
            "0",
            "--to-mt",
            "1",
            "--steps",
            "1",
            "--csv",
            str(tmp_path / "out.csv"),
        ],
    ):
        err = _check(argv, capsys, tmp_path)
        assert str(path.name) in err or "scene" in err.lower(), err


def test_a_good_scene_file_is_accepted(capsys, tmp_path):
    """Control: the template of the malformed files is itself valid."""
    path = tmp_path / "good.toml"
    path.write_text(GOOD_SCENE)
    out = tmp_path / "good.xml"
    rc, _, err = _run(["export", str(path), "-o", str(out)], capsys)
    assert rc == 0, err
    assert out.is_file()


def test_subprocess_bad_input_is_one_line_without_traceback(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out_file = tmp_path / "out.xml"
    proc = subprocess.run(
        [sys.executable, "-m", "magbots", "export", "no-such-scene", "-o", str(out_file)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    _assert_one_line_error(proc.returncode, proc.stdout, proc.stderr, ["subprocess export"])
    assert not out_file.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == []
