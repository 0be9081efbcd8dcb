"""The exported model (``magbots export``): the field is its control, in mT, within the coil
limit, and that control reproduces the built model's torque m x B; ``magbots view`` says
in one line when no display is there."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from magbots.cli import main
from magbots.commands import view
from magbots.field_control import ANCHOR_DISTANCE_M, field_actuator_name
from magbots.physics import build
from magbots.scene import load_scene


@pytest.mark.parametrize("scene", ["crawler", "frog-swimmer", "cantilever"])
def test_exported_field_control_reproduces_the_torque(tmp_path, scene, capsys):
    out = tmp_path / "m.xml"
    assert main(["export", scene, "-o", str(out), "--preset", "fast"]) == 0
    assert "field_Bz_mT" in capsys.readouterr().out
    text = out.read_text()
    assert "B_z in mT" in text and "coil limit" in text  # the units are in the file
    exported = mujoco.MjModel.from_xml_path(str(out))
    built = build(load_scene(scene), "fast")
    act = exported.actuator(field_actuator_name("z"))
    limit = built.scene.field.coil_limit_mT
    assert exported.actuator_ctrllimited[act.id]
    assert list(exported.actuator_ctrlrange[act.id]) == [-limit, limit]
    # one field control per axis, and the dampers
    assert exported.nu == len(built.field_actuators) + len(built.stabilizer_actuators)
    # The reference: the built model as magbots runs it, written the same way (MJCF prints
    # positions to about 6 digits, which moves the torque by ~1e-5 against the in-memory model).
    raw = tmp_path / "raw.xml"
    assert main(["export", scene, "-o", str(raw), "--preset", "fast", "--per-segment"]) == 0
    reference = mujoco.MjModel.from_xml_path(str(raw))
    rng = np.random.default_rng(3)
    for b_mT in (-35.0, 12.0, 190.0):
        q = built.model.qpos0 + rng.normal(0.0, 0.4, built.model.nq)
        d_ref, d_exp, d_mem = mujoco.MjData(reference), mujoco.MjData(exported), mujoco.MjData(built.model)
        for d in (d_ref, d_exp, d_mem):
            d.qpos[:] = q
        built.set_field(d_ref, np.array([0.0, 0.0, b_mT * 1e-3]))
        built.set_field(d_mem, np.array([0.0, 0.0, b_mT * 1e-3]))
        d_ref.ctrl[built.stabilizer_actuators] = 0.0  # qvel = 0: the dampers exert nothing anyway
        d_exp.ctrl[act.id] = b_mT
        for model, d in ((reference, d_ref), (exported, d_exp), (built.model, d_mem)):
            mujoco.mj_forward(model, d)
        hinges = built.hinge_dofs
        tau, tau_exp = d_ref.qfrc_actuator[hinges], d_exp.qfrc_actuator[hinges]
        # the anchors' finite distance tilts each branch by at most r / D (~1e-6 here)
        assert np.abs(tau_exp - tau).max() < 1e-6 * np.abs(tau).max() + 1e-15, (scene, b_mT)
        assert np.abs(tau_exp - d_mem.qfrc_actuator[hinges]).max() < 1e-4 * np.abs(tau).max(), (scene, b_mT)
        root = built.root_dofs
        if len(root):  # a uniform field exerts no net force: the slides feel (almost) none
            sites = built.field_actuators["z"]
            site_force = abs(b_mT) * 1e-3 * np.abs(built.model.actuator_gear[sites, :3]).max()
            r_max = 2.0 * float(np.linalg.norm(d_exp.xpos, axis=1).max())  # m, the structure's reach
            bound = len(sites) * site_force * r_max / ANCHOR_DISTANCE_M
            assert np.abs(d_exp.qfrc_actuator[root[:2]]).max() < bound


def test_exported_in_plane_field_controls_reproduce_the_torque(tmp_path, capsys):
    """A ring lies in the x-y plane under an in-plane field: one control per in-plane axis
    (the export once failed on the y axis), and together they give the built model's m x B."""
    out = tmp_path / "ring.xml"
    assert main(["export", "ring-outside", "-o", str(out), "--preset", "fast"]) == 0
    assert "field_Bx_mT, field_By_mT" in capsys.readouterr().out
    exported = mujoco.MjModel.from_xml_path(str(out))
    built = build(load_scene("ring-outside"), "fast")
    bx, by = (exported.actuator(field_actuator_name(a)).id for a in ("x", "y"))
    rng = np.random.default_rng(5)
    for b_mT in ((-30.0, 10.0), (4.0, -25.0)):
        q = built.model.qpos0 + rng.normal(0.0, 0.2, built.model.nq)
        d_exp, d_mem = mujoco.MjData(exported), mujoco.MjData(built.model)
        d_exp.qpos[:] = q
        d_mem.qpos[:] = q
        d_exp.ctrl[[bx, by]] = b_mT
        built.set_field(d_mem, np.array([b_mT[0], b_mT[1], 0.0]) * 1e-3)
        mujoco.mj_forward(exported, d_exp)
        mujoco.mj_forward(built.model, d_mem)
        hinges = built.hinge_dofs
        tau = d_mem.qfrc_actuator[hinges]
        assert np.abs(tau).max() > 0
        # MJCF's printed digits and the anchors' finite distance, as above
        assert np.abs(d_exp.qfrc_actuator[hinges] - tau).max() < 1e-4 * np.abs(tau).max(), b_mT


def test_exported_model_steps_and_frames_the_robot(tmp_path):
    out = tmp_path / "c.xml"
    assert main(["export", "crawler", "-o", str(out), "--preset", "fast"]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    built = build(load_scene("crawler"), "fast")
    assert m.stat.extent == pytest.approx(built.model.stat.extent)  # not the far anchors
    assert m.dof_damping[built.hinge_dofs].min() > 0  # the rollouts' elastomer damping
    d = mujoco.MjData(m)
    d.ctrl[m.actuator(field_actuator_name("z")).id] = 28.0
    mujoco.mj_step(m, d, 500)
    assert np.isfinite(d.qpos).all() and d.warning.number.sum() == 0


def test_per_segment_export_is_the_built_model(tmp_path):
    out = tmp_path / "raw.xml"
    assert main(["export", "eight-cell", "-o", str(out), "--per-segment", "--preset", "fast"]) == 0
    assert mujoco.MjModel.from_xml_path(str(out)).nu == build(load_scene("eight-cell"), "fast").model.nu


def test_view_without_a_display_says_so_in_one_line(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(view.sys, "platform", "linux")
    assert main(["view", "crawler", "--preset", "fast"]) == view.EXIT_NO_DISPLAY
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no display" in err and "magbots export" in err
    assert main(["view", "no-such-scene"]) == 2  # bad input first, as everywhere


def test_view_opens_the_viewer_with_the_field_as_control(monkeypatch, capsys):
    pytest.importorskip("glfw")
    import mujoco.viewer

    seen = {}

    def launch(model, data):
        seen["ctrl"] = float(data.ctrl[model.actuator(field_actuator_name("z")).id])
        seen["range"] = model.actuator_ctrlrange[model.actuator(field_actuator_name("z")).id].tolist()

    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(mujoco.viewer, "launch", launch)
    assert main(["view", "crawler", "--preset", "fast", "--field-mt", "15"]) == 0
    assert seen == {"ctrl": 15.0, "range": [-200.0, 200.0]}
