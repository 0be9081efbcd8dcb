"""The FE derivation of the default joint model, re-run (issue 9; docs/fidelity.md, "The
derivation, re-run as a test").

assets/joints.toml holds numbers read off FE moment-angle curves (magbots/reference/joints.py)
by the rules its comments give. These tests compute the curves' points again, on the
default mesh (MeshParams(), the mesh the shipped numbers were read on), apply the same
rules (derive_fold_stiffness at the crease's closing found by fold_to_closing, derive_stop)
and compare with the numbers in the file, read from the file: a number changed by 10 % there,
or an FE change that moves the derivation, fails here.

Tolerances: 5 % on a stiffness (the file gives two significant figures, a rounding of up to
5 %; the derivation gives 1.032e-5 against the file's 1.0e-5 and 1.234e-4 against 1.2e-4,
and a 10 % change of the file lands 6.6 % or more away) and 1 deg on the stop angle (the file
gives it to the degree; the derivation gives 81.9 deg against 82, and 81.2-82.8 deg on
meshes from half to twice the default). The A closing itself (105.1 deg, 1.032e-5 N m/rad on
the default mesh) is held to 1 deg and 1 %, so an FE change that moves it fails even inside
the file's 5 %. The A fold is not mesh-converged (docs/fidelity.md, "A joint, film inside the
fold": 6.5e-6 on refined(6), ~5.8e-6 extrapolated): these tests guard the derivation on the
default mesh, not the continuum value.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

pytest.importorskip("skfem")

from magbots.physics.joint_model import JOINTS_FILE
from magbots.reference.joints import (
    FOLD_FIELDS_MT,
    OUTSIDE_FIELD_DEG,
    SNAP_JUMP_DEG,
    STOP_FIELDS_MT,
    JointCurve,
    closing_angle_deg,
    derive_fold_stiffness,
    derive_stop,
    fold_rule_alternatives,
    fold_to_closing,
    joint_curve,
)

STIFFNESS_RTOL = 0.05
STOP_ATOL_DEG = 1.0
#: the default mesh's closing (fold_to_closing(FOLD_FIELDS_MT)): angle (deg) and 2 E / theta^2
CLOSING_DEG = 105.1
CLOSING_ATOL_DEG = 1.0
CLOSING_K = 1.032e-5


@pytest.fixture(scope="module")
def shipped() -> dict:
    with JOINTS_FILE.open("rb") as f:
        return tomllib.load(f)


def _curve(kind: str, angles_deg, moments_Nm, energies_J, closed_at_mT=None) -> JointCurve:
    n = len(angles_deg)
    return JointCurve(kind, 0.0, fields_mT=[float(f) for f in range(1, n + 1)], moment_Nm=list(moments_Nm),
                      turning_rad=[math.radians(a) for a in angles_deg],
                      joint_rad=[math.radians(a) for a in angles_deg], film_J=list(energies_J),
                      cells_J=[0.0] * n, film_crossing_m=[0.0] * n, closed_at_mT=closed_at_mT,
                      closed_by=None if closed_at_mT is None else "snap")


def test_the_rules_return_the_exact_springs_of_exact_curves():
    """The two rules on curves with known answers: a linear spring k stores E = k theta^2 / 2,
    so 2 E / theta^2 is k at every angle, and the fold rule reads it at the curve's last point
    when the curve ends at a located closing (here 4.0 mT, its last point at 4.0 mT); a curve
    with no closing, or whose last point lies farther below the closing than the bisection's
    tolerance, is refused; a line M = k (theta - theta_0) returns theta_0 and k, and a stop
    curve with a point before the slip is refused."""
    k = 1.0e-5
    angles = [60.0, 95.0, 103.0, 130.0]
    rad = [math.radians(a) for a in angles]
    # the spring's energy at the last point; twice it before (the rule must read the last one)
    energies = [k * (2.0 if i < 3 else 1.0) * t**2 / 2 for i, t in enumerate(rad)]
    spring = _curve("A", angles, [k * t for t in rad], energies, closed_at_mT=4.0)
    assert derive_fold_stiffness(spring) == pytest.approx(k, rel=1e-12)
    dense = [0.5 * i for i in range(1, 201)]
    dense_rad = [math.radians(a) for a in dense]
    dense_spring = _curve("A", dense, [k * t for t in dense_rad], [k * t**2 / 2 for t in dense_rad],
                          closed_at_mT=200.0)
    alt = fold_rule_alternatives(dense_spring)
    assert alt == pytest.approx(dict.fromkeys(alt, k), rel=1e-4)  # every alternative rule: k
    with pytest.raises(ValueError, match="closing"):
        derive_fold_stiffness(_curve("A", angles, [0.0] * 4, [1e-5] * 4))
    with pytest.raises(ValueError, match="closing"):
        derive_fold_stiffness(_curve("A", angles, [0.0] * 4, [1e-5] * 4, closed_at_mT=4.1))
    theta0, kb = 82.0, 1.2e-4
    stops = [89.0, 97.0, 116.0]
    line = _curve("S", [-a for a in stops], [-kb * math.radians(a - theta0) for a in stops], [0.0] * 3)
    got = derive_stop(line)
    assert got == pytest.approx((theta0, kb), rel=1e-9)
    with pytest.raises(ValueError, match="past the slip"):
        derive_stop(_curve("S", [-57.0, -97.0], [-1e-6, -3e-5], [0.0, 0.0]))


def test_a_fold_stiffness_is_the_fe_energy_equivalent_spring_at_the_crease_closing(shipped):
    """[asymmetric] fold_stiffness_Nm_per_rad: the A joint folded with its film inside (field
    at +170 deg) up to the closing of its crease; on the default mesh the film's free surface
    is open at 1.0 mT (101.9 deg) and crosses itself at 1.05 mT (105.8 deg); bisected to
    CLOSING_FIELD_RTOL, the last open state is at CLOSING_DEG, where 2 E / theta^2 is
    CLOSING_K N m/rad."""
    curve = fold_to_closing(FOLD_FIELDS_MT)
    assert curve.closed_by == "film contact"
    assert curve.film_crossing_m[0] == 0.0 and curve.fields_mT[0] == 1.0  # 1.0 mT: open
    assert closing_angle_deg(curve) == pytest.approx(CLOSING_DEG, abs=CLOSING_ATOL_DEG)
    derived = derive_fold_stiffness(curve)
    assert derived == pytest.approx(CLOSING_K, rel=1e-2)  # the derivation itself (FE changes)
    fold = float(shipped["asymmetric"]["fold_stiffness_Nm_per_rad"])
    assert fold == pytest.approx(derived, rel=STIFFNESS_RTOL)


def test_a_coarse_step_is_not_a_snap_and_the_closing_is_refused_outside_its_fields():
    """A field step from 0.6 to 1.0 mT folds the joint by 25 deg (77.3 to 101.9), more than
    SNAP_JUMP_DEG: fold_to_closing first reads it as a snap, bisects (here to 10 %), solves
    1.0 mT again from 0.9 mT, finds it open and goes on to the film contact at 1.05 mT; the
    rule then reads 1.0 mT (101.9 deg, 1.0285e-5 N m/rad). Fields that never close, and
    unordered fields, are refused."""
    curve = fold_to_closing((0.6, 1.0, 1.05), rtol=0.1)
    assert curve.closed_by == "film contact" and curve.closed_at_mT == 1.05
    assert curve.fields_mT == pytest.approx([0.6, 0.8, 0.9, 1.0], abs=1e-12)
    assert np.all(np.diff(np.degrees(curve.joint_rad)) < SNAP_JUMP_DEG)
    assert closing_angle_deg(curve) == pytest.approx(101.85, abs=0.1)
    assert derive_fold_stiffness(curve, rtol=0.1) == pytest.approx(1.0285e-5, rel=1e-2)
    with pytest.raises(ValueError, match="does not close"):
        fold_to_closing((0.05,))
    with pytest.raises(ValueError, match="fields_mT"):
        fold_to_closing((1.0, 0.5))


def test_s_outside_stop_and_its_stiffness_are_the_fe_line_past_the_slip(shipped):
    """[symmetric] outside_stop_deg and block_stiffness_Nm_per_rad: the S joint (2 mm gap,
    the file's gap_m) folded with its film outside (field at -170 deg) past the slip of its
    corners; the least-squares line through its points at 0.5-10 mT (89-116 deg) crosses zero
    moment at 81.9 deg with a slope of 1.234e-4 N m/rad."""
    assert float(shipped["symmetric"]["gap_m"]) == 2.0e-3  # the curve's geometry
    curve = joint_curve("S", list(STOP_FIELDS_MT), OUTSIDE_FIELD_DEG)
    assert curve.failed_at_mT == []
    assert np.all(np.diff(np.abs(curve.joint_rad)) > 0)  # one branch: the end faces in contact
    theta0_deg, k = derive_stop(curve)
    s = shipped["symmetric"]
    assert float(s["outside_stop_deg"]) == pytest.approx(theta0_deg, abs=STOP_ATOL_DEG)
    assert float(s["block_stiffness_Nm_per_rad"]) == pytest.approx(k, rel=STIFFNESS_RTOL)
