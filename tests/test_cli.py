"""The CLI's JSON keys are a contract (README "CLI"): scripts parse them."""

from __future__ import annotations

import csv
import json

import mujoco
import numpy as np
from contracts import STATIC_KEYS, STIFFNESS_KEYS

from magbots.cli import main
from magbots.physics import build
from magbots.scene import load_scene


def run_json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_static_json_contract(capsys):
    out = run_json(
        capsys, ["static", "two-cell-a", "--field-mt", "-5", "--preset", "fast", "--json"]
    )
    assert STATIC_KEYS <= set(out)
    assert set(out["strain_energy_mJ"]) == {"film", "cells", "total"}
    assert out["scene"] == "two-cell-a" and out["field_mT"] == -5.0 and out["converged"] is True
    pts = out["shape_mm"]
    assert len(pts) > 2 and all(len(p) == 2 for p in pts)
    zs = [p[1] for p in pts]
    assert abs(out["amplitude_mm"] - (max(zs) - min(zs))) < 1e-5
    e = out["strain_energy_mJ"]
    assert abs(e["total"] - e["film"] - e["cells"]) < 1e-12


def test_sweep_json_csv_plot(capsys, tmp_path):
    csv_path, png = tmp_path / "s.csv", tmp_path / "s.png"
    out = run_json(
        capsys,
        [
            "sweep",
            "two-cell-s",
            "--from-mt",
            "0",
            "--to-mt",
            "6",
            "--steps",
            "2",
            "--preset",
            "fast",
            "--json",
            "--csv",
            str(csv_path),
            "--plot",
            str(png),
        ],
    )
    assert [p["field_mT"] for p in out["points"]] == [0.0, 3.0, 6.0]
    assert all(STATIC_KEYS <= set(p) for p in out["points"])
    rows = list(csv.DictReader(csv_path.open()))
    assert len(rows) == 3 and float(rows[2]["field_mT"]) == 6.0
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left


def test_scenes_and_export(capsys, tmp_path):
    out = run_json(capsys, ["scenes", "--json"])
    names = {s["name"] for s in out["scenes"]}
    assert {"cantilever", "eight-cell"} <= names
    assert all(s["effects"] for s in out["scenes"])
    xml = tmp_path / "e.xml"
    # --per-segment: the built model as it is (the default export drives it by one field
    # control per axis: tests/test_api.py checks that one)
    assert main(["export", "eight-cell", "-o", str(xml), "--preset", "fast", "--per-segment"]) == 0
    capsys.readouterr()
    exported = mujoco.MjModel.from_xml_path(str(xml))  # plain MuJoCo, no magbots
    built = build(load_scene("eight-cell"), "fast")
    ours = built.model
    assert (exported.nq, exported.nv, exported.nu, exported.nbody, exported.ntendon) == (
        ours.nq, ours.nv, ours.nu, ours.nbody, ours.ntendon)
    # MjSpec.to_xml writes 6 significant digits (MuJoCo 4.0.1): the exported numbers agree to
    # that, not to the last bit
    np.testing.assert_allclose(exported.body_mass, ours.body_mass, rtol=1e-5)
    np.testing.assert_allclose(exported.jnt_stiffness, ours.jnt_stiffness, rtol=1e-5)
    np.testing.assert_allclose(exported.tendon_stiffness, ours.tendon_stiffness, rtol=1e-5)
    np.testing.assert_allclose(exported.actuator_gear, ours.actuator_gear, rtol=1e-5, atol=1e-12)
    # the same field on both (ctrl in tesla per actuator), 200 steps: the same motion
    a, b = mujoco.MjData(exported), mujoco.MjData(ours)
    built.set_field(b, np.array([0.0, 0.0, 0.01]))
    a.ctrl[:] = b.ctrl
    mujoco.mj_step(exported, a, 200)
    mujoco.mj_step(ours, b, 200)
    moved = float(np.max(np.abs(b.qpos - ours.qpos0)))
    assert moved > 1e-2  # the chain folds
    assert float(np.max(np.abs(a.qpos - b.qpos))) < 1e-4 * moved


def test_bad_input_one_line_no_traceback(capsys, tmp_path):
    cases = [
        (["static", "nope", "--field-mt", "1"], "unknown scene 'nope'"),
        (["static", "eight-cell", "--field-mt", "inf"], "allowed: a finite value"),
        (["static", "eight-cell", "--field-mt", "2000"], "within +/-1000"),
        (["static", "eight-cell", "--field-mt", "abc"], "not a number"),
        (["sweep", "eight-cell", "--from-mt", "0", "--to-mt", "1", "--steps", "0"], "integer >= 1"),
        (
            [
                "sweep",
                "eight-cell",
                "--from-mt",
                "0",
                "--to-mt",
                "1",
                "--steps",
                "1",
                "--csv",
                str(tmp_path / "missing" / "x.csv"),
            ],
            "an existing folder",
        ),
    ]
    for argv, fragment in cases:
        try:
            code = main(argv)
        except SystemExit as e:  # argparse errors exit through parser.exit
            code = e.code
        err = capsys.readouterr().err.strip()
        assert code != 0, argv
        assert fragment in err, (argv, err)
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err


def test_stiffness_json_contract(capsys):
    out = run_json(capsys, ["stiffness", "ring-outside", "--field-mt", "-10", "--preset", "fast", "--json"])
    assert STIFFNESS_KEYS <= set(out)
    assert set(out["strain_check"]) == {"strain", "effective_stiffness_kPa", "relative_difference"}
    assert out["converged"] is True and out["effective_stiffness_kPa"] > 0.0
    assert out["axial_limit_kPa"] > 10.0 * out["effective_stiffness_kPa"]
