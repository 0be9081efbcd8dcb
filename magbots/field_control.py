"""A model whose field is its controls: one actuator per field axis, ctrl = B in mT,
ctrlrange = the scene's coil limit, for MuJoCo's own viewer (``magbots export``,
``magbots view``) where a user drags the field.

The built model (:mod:`magbots.physics.magnetic`) applies tau = m x B with a pair of site
actuators per magnetic segment and field axis: site n gets the force q B e_a and site s
gets -q B e_a (q = |m| / l, a world-frame gear), so every one of those actuators needs the
same ctrl B_a. MuJoCo has no way to drive many actuators from one ctrl, so here they are
replaced, per axis, by one spatial tendon with a branch per site (MuJoCo's pulleys: one
tendon, many branches, one tension) and one actuator on that tendon.

Each branch runs from the site to an anchor far away along the axis (distance
``ANCHOR_DISTANCE_M``), on the side opposite to the force the site must feel, so a tendon
force F pushes the site along the axis; the branch's pulley divisor q_ref / |q_i| scales it
to q_i B. The direction of a branch differs from the axis by at most r / D (r: the
structure's distance from the origin), and the sideways force this leaves acts over the
chain's length rather than a segment's, so the torque's relative error is about
(r / D) (chain length / segment length): measured 1.4e-5 at D = 1e6 m and 1.4e-8 at
D = 1e9 m for the crawler 1.3 m from the origin (tests/test_field_control.py checks 1e-6).
The actuator's gear is q_ref * 1e-3, so ctrl is B in mT. The magnetic stabilizer's dampers stay as they are
(ctrl = |B| in tesla, written by magbots' own loops; at 0 they exert nothing: leave them
there in the viewer, which is exact below their onset field, see docs/physics.md).
The anchors and tendons are in visual group 5, hidden by default, and the model's
statistic (extent, centre) is that of the structure, so the viewer frames the robot.
"""

from __future__ import annotations

import mujoco
import numpy as np

from magbots.physics.model import BuiltModel

#: How far the tendons' anchors sit from the origin (m); see the module docstring.
ANCHOR_DISTANCE_M = 1.0e9
_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}
HIDDEN_GROUP = 5


def field_actuator_name(axis: str) -> str:
    """The name of the actuator whose ctrl is B_axis in mT ("field_Bz_mT")."""
    return f"field_B{axis}_mT"


def field_control_spec(built: BuiltModel, damping_time_s: float | None = None) -> mujoco.MjSpec:
    """A copy of the built model's spec with one field actuator per axis (ctrl in mT), and
    the rollouts' elastomer damping b = k * damping_time_s on every hinge (default
    :data:`magbots.locomotion.DEFAULT_DAMPING_TIME_S`; 0: none), so the viewer moves as
    magbots' dynamics do."""
    from magbots.locomotion import DEFAULT_DAMPING_TIME_S

    tau = DEFAULT_DAMPING_TIME_S if damping_time_s is None else float(damping_time_s)
    m = built.model
    spec = built.spec.copy()
    for spring in built.film_springs + built.cell_springs:
        joint = spec.joint(m.joint(int(m.dof_jntid[spring.index])).name)
        joint.damping[0] = spring.stiffness_Nm_per_rad * tau
    limit_mT = float(built.scene.field.coil_limit_mT)
    for axis, ids in built.field_actuators.items():
        e = _AXES[axis]
        sites, charges = [], []
        for i in np.asarray(ids, dtype=int):
            gear = m.actuator_gear[i, :3]
            charge = float(gear @ e)  # A m: the force on the site per tesla along the axis
            sites.append(m.site(int(m.actuator_trnid[i, 0])).name)
            charges.append(charge)
            spec.delete(spec.actuator(m.actuator(int(i)).name))
        if not sites:
            continue
        anchors = {}
        for sign, tag in ((1.0, "plus"), (-1.0, "minus")):
            anchors[sign] = spec.worldbody.add_site(
                name=f"field_anchor_{axis}_{tag}", pos=(sign * ANCHOR_DISTANCE_M * e).tolist(),
                size=[1e-4, 1e-4, 1e-4], group=HIDDEN_GROUP,
            ).name
        q_ref = max(abs(c) for c in charges)
        tendon = spec.add_tendon(name=f"field_B{axis}", group=HIDDEN_GROUP)
        tendon.rgba = [0.0, 0.0, 0.0, 0.0]
        for k, (site, charge) in enumerate(zip(sites, charges, strict=True)):
            if k:
                tendon.wrap_pulley(q_ref / abs(charge))
            elif abs(charge) != q_ref:  # the first branch has divisor 1: start with the largest
                raise AssertionError("internal: first branch must carry q_ref")
            # a positive tension lengthens the branch: the anchor sits opposite the wanted force
            tendon.wrap_site(anchors[-np.sign(charge)])
            tendon.wrap_site(site)
        act = spec.add_actuator(name=field_actuator_name(axis), trntype=mujoco.mjtTrn.mjTRN_TENDON,
                                target=tendon.name)
        act.gear[0] = q_ref * 1e-3
        act.ctrllimited = True
        act.ctrlrange = [-limit_mT, limit_mT]
    spec.stat.extent = float(m.stat.extent)
    spec.stat.center = m.stat.center.tolist()
    return spec


def _first_largest(built: BuiltModel) -> None:
    """Order each axis' actuators so the largest charge comes first (divisor 1 branch)."""
    for axis, ids in list(built.field_actuators.items()):
        e = _AXES[axis]
        charges = np.abs(built.model.actuator_gear[np.asarray(ids, dtype=int), :3] @ e)
        built.field_actuators[axis] = np.asarray(ids)[np.argsort(-charges, kind="stable")]


def field_control_model(
    built: BuiltModel, damping_time_s: float | None = None
) -> tuple[mujoco.MjSpec, mujoco.MjModel]:
    """The spec and compiled model with the field as controls (see the module docstring)."""
    ordered = BuiltModel(**{**built.__dict__, "field_actuators": dict(built.field_actuators)})
    _first_largest(ordered)
    spec = field_control_spec(ordered, damping_time_s)
    return spec, spec.compile()


def documented_xml(built: BuiltModel, spec: mujoco.MjSpec) -> str:
    """The MJCF text with a comment that says what the controls are, in which units."""
    axes = ", ".join(f"{field_actuator_name(a)} = B_{a} in mT" for a in built.field_actuators)
    limit = built.scene.field.coil_limit_mT
    note = (
        f"\n  magbots scene {built.scene.name!r}, preset {built.preset.name!r}.\n"
        f"  Controls: {axes}; ctrlrange +/-{limit:g} mT (the scene's coil limit). The field is\n"
        "  uniform, world frame, z up; the torque is m x B on every magnetic segment\n"
        "  (magbots/field_control.py). In MuJoCo's simulate, drag these sliders.\n"
        "  *_field_damper: the magnetic stabilizer (ctrl |B| in T above its onset field,\n"
        "  see docs/physics.md); leave them at 0 here, exact below that onset.\n"
    )
    xml = spec.to_xml()
    head, sep, rest = xml.partition(">")
    return f"{head}{sep}\n  <!--{note.replace('--', '-')}  -->{rest}"


def set_field_mT(model: mujoco.MjModel, data: mujoco.MjData, field_mT: dict[str, float]) -> None:
    """Write B (mT per axis, e.g. {"z": 10}) into a field-control model's ctrl."""
    for axis, value in field_mT.items():
        data.ctrl[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, field_actuator_name(axis))] = value
