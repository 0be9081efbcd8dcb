"""The FE reference's joints and its command (issue 9): the physics the reduced model's
joint model stands for, and the `magbots reference` contract."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("skfem")

from contracts import STATIC_KEYS

from magbots.cli import main


def _reference(capsys, *args: str) -> tuple[int, dict]:
    rc = main(["reference", *args, "--json"])
    return rc, json.loads(capsys.readouterr().out)


def test_a_joint_folds_towards_its_film_and_is_blocked_the_other_way(capsys):
    """Protects the asymmetry of an A joint (cells touching, film on top): under -10 mT the
    two cells fold into a V towards the film (nearly flat, film energy), under +10 mT the
    contact of the cells' lower corners blocks the fold and the cells bend (cells energy)."""
    rc, easy = _reference(capsys, "two-cell-a", "--field-mt", "-10")
    assert rc == 0 and easy["converged"]
    rc, blocked = _reference(capsys, "two-cell-a", "--field-mt", "10")
    assert rc == 0 and blocked["converged"]
    assert easy["joint_modes"] == ["valley-fold"]
    assert blocked["joint_modes"] == ["mountain-bend"]
    e_easy, e_blocked = easy["strain_energy_mJ"], blocked["strain_energy_mJ"]
    assert e_easy["film"] > e_easy["cells"]
    assert e_blocked["cells"] > 5 * e_blocked["film"]
    assert abs(easy["joint_turning_deg"][0][0]) > 3 * abs(blocked["joint_turning_deg"][0][0])


def test_reference_prints_the_static_keys_plus_mesh(capsys):
    rc, p = _reference(capsys, "cantilever", "--field-mt", "5")
    assert rc == 0
    assert STATIC_KEYS | {"mesh"} <= set(p)
    assert set(p["strain_energy_mJ"]) == {"film", "cells", "total"}
    assert p["mesh"]["dofs"] == 2 * p["mesh"]["nodes"] > 0
    # work of the field = twice the stored energy in the linear regime (uniform couple)
    assert -p["magnetic_energy_mJ"] == pytest.approx(2 * p["strain_energy_mJ"]["total"], rel=0.05)


@pytest.mark.parametrize(
    "args",
    [
        ["nosuch-scene", "--field-mt", "1"],
        ["cantilever", "--field-mt", "nan"],
        ["cantilever", "--field-mt", "1", "--refine", "0"],
        ["cantilever", "--field-mt", "1", "--out", "/no/such/folder/x.json"],
    ],
)
def test_bad_input_is_one_clear_error(args, capsys):
    try:
        rc = main(["reference", *args])
    except SystemExit as e:
        rc = e.code
    assert rc == 2
    assert "error" in capsys.readouterr().err
