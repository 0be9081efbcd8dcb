"""The magnetic-interaction effect's cuboid model against magpylib-force's own force and
torque computation (two cells 15 x 7 x 2 mm, M = 109 kA/m), at gaps from contact to 5 mm,
end to end, face to face and tilted; and Newton's third law."""

from __future__ import annotations

import numpy as np
import pytest

magpy = pytest.importorskip("magpylib")
mf = pytest.importorskip("magpylib_force")

from scipy.spatial.transform import Rotation  # noqa: E402

from magbots.physics.magnetic_interaction import MU0, CellCuboid, MagneticInteraction  # noqa: E402

L, W, T, M = 15e-3, 7e-3, 2e-3, 109e3
#: the reference's own meshing (magpylib-force, target cuboid cells): MUJOCO4.md's setting
REFERENCE_MESH = (30, 8, 14)


def _rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _cases(gap: float):
    tilt = 0.35  # 20 degrees
    yield "end-end", np.array([L + gap, 0, 0]), np.eye(3), (1, 0, 0), (1, 0, 0)
    yield "face-antiparallel", np.array([0, 0, T + gap]), np.eye(3), (1, 0, 0), (-1, 0, 0)
    yield (
        "end-tilted",
        np.array([L / 2 + gap + L / 2 * np.cos(tilt) + T / 2 * np.sin(tilt), 0, L / 2 * np.sin(tilt)]),
        _rot_y(-tilt),
        (1, 0, 0),
        (1, 0, 0),
    )


def _model(m1, m2) -> MagneticInteraction:
    cells = [
        CellCuboid((0,), 0.0, np.array([L, W, T]), M * np.array(m1, float)),
        CellCuboid((0,), 0.0, np.array([L, W, T]), M * np.array(m2, float)),
    ]
    return MagneticInteraction.from_cuboids(cells)


def _reference(centre, frame, m1, m2):
    src = magpy.magnet.Cuboid(dimension=(L, W, T), polarization=MU0 * M * np.array(m1, float))
    tgt = magpy.magnet.Cuboid(
        dimension=(L, W, T),
        polarization=MU0 * M * np.array(m2, float),
        position=centre,
        orientation=Rotation.from_matrix(frame),
    )
    tgt.meshing = REFERENCE_MESH
    force, torque = mf.getFT(src, tgt, anchor=centre)
    return np.asarray(force), np.asarray(torque)


#: (gap m, force tolerance, torque tolerance): measured errors are 0.0-0.6 % at >= 1 mm,
#: 1.3-2.3 % at 0.5 mm, 3-6 % (force) and up to 19 % (the tilted pair's torque) at contact,
#: where the reference mesh itself is coarsest against the field's edge singularity
#: (MUJOCO4.md: the exact closed form gives 0.103 N end to end at contact, as does our model).
TOLERANCES = [
    (1e-9, 0.08, 0.25),
    (1e-4, 0.07, 0.15),
    (5e-4, 0.03, 0.04),
    (1e-3, 0.01, 0.02),
    (2e-3, 0.01, 0.01),
    (5e-3, 0.01, 0.01),
]


@pytest.mark.parametrize("gap,force_tol,torque_tol", TOLERANCES)
def test_cuboid_model_against_magpylib_force(gap, force_tol, torque_tol):
    for name, centre, frame, m1, m2 in _cases(gap):
        model = _model(m1, m2)
        forces, torques = model.wrenches(np.array([np.zeros(3), centre]), np.array([np.eye(3), frame]))
        ref_f, ref_t = _reference(centre, frame, m1, m2)
        err = np.linalg.norm(forces[1] - ref_f) / np.linalg.norm(ref_f)
        assert err < force_tol, f"{name} at {gap * 1e3:.1f} mm: force error {err:.1%}"
        if np.linalg.norm(ref_t) > 1e-7:
            terr = np.linalg.norm(torques[1] - ref_t) / np.linalg.norm(ref_t)
            assert terr < torque_tol, f"{name} at {gap * 1e3:.1f} mm: torque error {terr:.1%}"


def test_attraction_signs_and_third_law():
    """End to end, parallel: attraction; face to face, parallel: repulsion; the two cells'
    forces are equal and opposite."""
    centres = np.array([np.zeros(3), [L + 1e-3, 0, 0]])
    frames = np.array([np.eye(3), np.eye(3)])
    f, _ = _model((1, 0, 0), (1, 0, 0)).wrenches(centres, frames)
    assert f[1][0] < 0 < f[0][0]  # pulled together
    np.testing.assert_allclose(f[0], -f[1], rtol=0.02, atol=1e-6)
    f, _ = _model((1, 0, 0), (1, 0, 0)).wrenches(np.array([np.zeros(3), [0, 0, T + 1e-3]]), frames)
    assert f[1][2] > 0  # pushed apart


def test_far_pairs_are_cut_off():
    model = _model((1, 0, 0), (1, 0, 0))
    far = np.array([np.zeros(3), [4 * L, 0, 0]])
    f, t = model.wrenches(far, np.array([np.eye(3), np.eye(3)]))
    assert not np.any(f) and not np.any(t)
