"""SPEC 2.7's close-packed cross (issue 10, docs/metamaterials.md "Where the model
disagrees"): which reading of ring-inside's corners gives it. With every film inside no
cross forms (the corners would have to turn against their stops); with the corner films on
the outer face (``sides = "+/-/+/-/+/-/+/-"``, the side-middle films inside) the ring makes
the star at -10 mT, the octagon at 0.5-1 mT and the close-packed cross at +10 mT, and it is
the magnetic attraction that pulls the cross shut: without it the same ring is still open
(no contact) at +10 mT. Numbers measured at the scene's balanced preset with the FE joints
(docs/metamaterials.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from magbots.physics import build
from magbots.reports_2d import field_vector_T, make_solver, point
from magbots.scene import load_scene

RING_INSIDE = Path(__file__).resolve().parents[1] / "magbots" / "envs" / "ring-inside.toml"
MIXED = 'sides = "+/-/+/-/+/-/+/-"'


def _variant(tmp_path: Path, interaction: bool = True) -> Path:
    """ring-inside.toml with the corner films on the outer face (joints 1, 3, 5, 7)."""
    text = RING_INSIDE.read_text()
    assert 'sides = "+"' in text
    text = text.replace('sides = "+"', MIXED)
    if not interaction:
        text = text.replace(', "magnetic-interaction"', "")
    path = tmp_path / ("ring-mixed.toml" if interaction else "ring-mixed-noint.toml")
    path.write_text(text)
    return path


def _solve(built, solver, field_mT: float) -> dict:
    return point(built, solver, solver.solve(field_vector_T(built.scene, field_mT)))


def test_inside_films_give_no_cross_up_to_the_field_range():
    """Every film inside: the corners are blocked at rest (q >= 0) and the cross needs them
    at q = -180 deg; at +40 mT the ring is still an open octagon, no cells touching."""
    built = build(load_scene("ring-inside"), "fast")
    s = make_solver(built, "newton")
    p = _solve(built, s, 40.0)
    assert p["converged"] and p["mode"] == "octagon" and p["contacts"] == 0
    assert p["joint_modes"][1::2] == ["in-bend"] * 4  # the corners bend, never fold


def test_mixed_films_star_octagon_then_close_packed_cross(tmp_path, monkeypatch):
    pytest.importorskip("magpylib")
    from magbots import statics_planar

    # the fixed-point load's cold solve reaches the cross only in one 10 mT step from the
    # flat ring: its solves at 2-7.5 mT fail (docs/metamaterials.md), and the default
    # field sub-step with contact is 5 mT
    monkeypatch.setattr(statics_planar, "CONTACT_FIELD_STEP_T", 0.01)
    scene = load_scene(str(_variant(tmp_path)))
    assert [j.side for j in scene.structure.joints] == [1, -1] * 4
    built = build(scene)
    s = make_solver(built, "newton")
    star = _solve(built, s, -10.0)  # measured 0.740
    assert star["converged"] and star["mode"] == "star" and 0.6 < star["area_ratio"] < 0.9
    s.reset()
    s.data.qpos[:] = s.model.qpos0
    for field_mT in (0.5, 1.0):  # measured area 1.314, 1.418
        octagon = _solve(built, s, field_mT)
        assert octagon["converged"] and octagon["mode"] == "octagon" and octagon["area_ratio"] > 1.25
    s = make_solver(built, "newton")  # cold at +10 mT, as `magbots static` does
    # with the interaction as an energy term (issue 10) the descent from the flat ring lands
    # on a close-packed state with two side middles bent in ("flower": area 0.0040, 8
    # contacts, interaction -0.69 mJ, total -1.459 mJ); the symmetric cross (area 0.0076,
    # interaction -0.21 mJ, total -1.656 mJ) is a stable equilibrium of the same energy, the
    # old fixed-point path's cold solve (docs/metamaterials.md)
    cross = _solve(built, s, 10.0)
    assert cross["converged"] and cross["mode"] in ("close-packed cross", "flower")
    assert cross["area_ratio"] < 0.02 and cross["contacts"] >= 4
    assert cross["interaction_energy_mJ"] < -0.1
    # the corners (outside films) fold the other way from the middles' hairpins
    assert cross["joint_modes"][1::2] == ["in-fold"] * 4
    # total energy (strain - m.B + interaction) far below the flat ring's (0 at any field)
    total = cross["strain_energy_mJ"]["total"] + cross["magnetic_energy_mJ"] + cross["interaction_energy_mJ"]
    assert total < -1.0  # measured -1.459 mJ


def test_mixed_films_stay_open_without_the_attraction(tmp_path):
    """The same ring without magnetic-interaction folds towards the cross continuously but
    its cells do not touch at +10 mT (measured area 0.428, no contact): the attraction is
    what shuts it."""
    built = build(load_scene(str(_variant(tmp_path, interaction=False))))
    assert built.interaction is None
    s = make_solver(built, "newton")
    p = _solve(built, s, 10.0)
    assert p["converged"] and p["contacts"] == 0 and p["mode"] == "octagon"
    assert p["area_ratio"] > 0.3
    np.testing.assert_allclose(p["area_ratio"], 0.428, atol=0.02)


def test_the_energy_model_follows_the_octagons_snap(tmp_path, monkeypatch):
    """With the interaction as an energy term (statics_planar.INTERACTION_MODEL "energy"),
    the corner-films-outside ring swept 0 -> 8 mT in 9 steps: every point is the energy
    Newton's, converged; the octagon (area above 1.25) holds to 0.9 mT, and the point past
    its limit (1.78 mT) is flagged snapped with energy released, into a close-packed state
    (area below 0.02, cells touching) that the later points keep. With the default
    fixed-point load the warm solve cannot cross that limit (docs/metamaterials.md)."""
    from magbots import api, statics_planar

    monkeypatch.setattr(statics_planar, "INTERACTION_MODEL", "energy")
    points = api.sweep(str(_variant(tmp_path)), 0.0, 8.0, 9).to_dict()["points"]
    assert all(p["converged"] and p["static_method"] == "newton" for p in points)
    assert points[1]["area_ratio"] > 1.25 and not points[1]["snapped"]
    snaps = [p for p in points if p["snapped"]]
    assert len(snaps) == 1 and snaps[0]["field_mT"] == pytest.approx(16 / 9)
    assert snaps[0]["energy_released_mJ"] > 0.1
    assert all(p["area_ratio"] < 0.02 and p["contacts"] > 0 for p in points[2:])
