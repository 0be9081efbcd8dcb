"""The FE derivation of the default joint model, re-run (issue 9; docs/fidelity.md, "The
derivation, re-run as a test").

assets/joints.toml holds numbers read off FE moment-angle curves (magbots/reference/joints.py)
by the rules its comments give. These tests compute the curves' points again, on the
default mesh (MeshParams(), the mesh the shipped numbers were read on), apply the same
rules (derive_fold_stiffness, derive_stop) and compare with the numbers in the file, read
from the file: a number changed by 10 % there, or an FE change that moves the derivation,
fails here.

Tolerances: 5 % on a stiffness (the file gives two significant figures, a rounding of up to
5 %; the derivation gives 1.024e-5 against the file's 1.0e-5 and 1.228e-4 against 1.2e-4,
and a 10 % change of the file lands 7 % or more away) and 1 deg on the stop angle (the file
gives it to the degree; the derivation gives 81.8 deg against 82, and 81.2-81.8 deg on
meshes from half to twice the default). The mesh itself is not converged for the A fold
(docs/fidelity.md): these tests guard the derivation, not the continuum value.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

pytest.importorskip("skfem")

from magbots.physics.joint_model import JOINTS_FILE
from magbots.reference.joints import (
    EASY_FIELD_DEG,
    FOLD_FIELDS_MT,
    OUTSIDE_FIELD_DEG,
    STOP_FIELDS_MT,
    JointCurve,
    derive_fold_stiffness,
    derive_stop,
    joint_curve,
)

STIFFNESS_RTOL = 0.05
STOP_ATOL_DEG = 1.0


@pytest.fixture(scope="module")
def shipped() -> dict:
    with JOINTS_FILE.open("rb") as f:
        return tomllib.load(f)


def _curve(kind: str, angles_deg, moments_Nm, energies_J) -> JointCurve:
    n = len(angles_deg)
    return JointCurve(kind, 0.0, fields_mT=list(range(1, n + 1)), moment_Nm=list(moments_Nm),
                      turning_rad=[math.radians(a) for a in angles_deg],
                      joint_rad=[math.radians(a) for a in angles_deg], film_J=list(energies_J),
                      cells_J=[0.0] * n)


def test_the_rules_return_the_exact_springs_of_exact_curves():
    """The two rules on curves with known answers: a linear spring k stores E = k theta^2 / 2,
    so 2 E / theta^2 is k at every angle; a line M = k (theta - theta_0) returns theta_0 and
    k; a curve that snaps across 100 deg (no bracket within 10 deg) or a stop curve with a
    point before the slip is refused."""
    k = 1.0e-5
    angles = [60.0, 95.0, 103.0, 130.0]
    rad = [math.radians(a) for a in angles]
    spring = _curve("A", angles, [k * t for t in rad], [k * t**2 / 2 for t in rad])
    assert derive_fold_stiffness(spring) == pytest.approx(k, rel=1e-12)
    snap = _curve("A", [80.0, 160.0], [1e-5, 1e-6], [1e-5, 1e-5])
    with pytest.raises(ValueError, match="bracket 100"):
        derive_fold_stiffness(snap)
    theta0, kb = 82.0, 1.2e-4
    stops = [89.0, 97.0, 116.0]
    line = _curve("S", [-a for a in stops], [-kb * math.radians(a - theta0) for a in stops], [0.0] * 3)
    got = derive_stop(line)
    assert got == pytest.approx((theta0, kb), rel=1e-9)
    with pytest.raises(ValueError, match="past the slip"):
        derive_stop(_curve("S", [-57.0, -97.0], [-1e-6, -3e-5], [0.0, 0.0]))


def test_a_fold_stiffness_is_the_fe_energy_equivalent_spring_at_100_deg(shipped):
    """[asymmetric] fold_stiffness_Nm_per_rad: the A joint folded with its film inside (field
    at +170 deg) to about 100 deg; 2 E / theta^2 interpolated at 100 deg between the points at
    0.95 and 1.0 mT (97.9 and 101.9 deg) is 1.024e-5 N m/rad."""
    curve = joint_curve("A", list(FOLD_FIELDS_MT), EASY_FIELD_DEG)
    assert curve.failed_at_mT == []
    derived = derive_fold_stiffness(curve)
    fold = float(shipped["asymmetric"]["fold_stiffness_Nm_per_rad"])
    assert fold == pytest.approx(derived, rel=STIFFNESS_RTOL)


def test_s_outside_stop_and_its_stiffness_are_the_fe_line_past_the_slip(shipped):
    """[symmetric] outside_stop_deg and block_stiffness_Nm_per_rad: the S joint (2 mm gap,
    the file's gap_m) folded with its film outside (field at -170 deg) past the slip of its
    corners; the least-squares line through its points at 0.5-10 mT (89-116 deg) crosses zero
    moment at 81.8 deg with a slope of 1.228e-4 N m/rad."""
    assert float(shipped["symmetric"]["gap_m"]) == 2.0e-3  # the curve's geometry
    curve = joint_curve("S", list(STOP_FIELDS_MT), OUTSIDE_FIELD_DEG)
    assert curve.failed_at_mT == []
    assert np.all(np.diff(np.abs(curve.joint_rad)) > 0)  # one branch: the end faces in contact
    theta0_deg, k = derive_stop(curve)
    s = shipped["symmetric"]
    assert float(s["outside_stop_deg"]) == pytest.approx(theta0_deg, abs=STOP_ATOL_DEG)
    assert float(s["block_stiffness_Nm_per_rad"]) == pytest.approx(k, rel=STIFFNESS_RTOL)
