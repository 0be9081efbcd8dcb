"""Every shipped scene builds, holds only the effects it names, exports to plain MJCF; bad
scene files give one-line errors naming the file, the key, the value and what is allowed."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from magbots.errors import SceneError
from magbots.physics import build
from magbots.physics.substrate import FLOOR_GEOM
from magbots.scene import KNOWN_EFFECTS, load_scene, scene_names

SCENES = scene_names()


def effects_in_model(model: mujoco.MjModel) -> set[str]:
    """What a compiled model actually simulates, read back from the model alone."""
    found = set()
    if model.nu > 0 and any(model.actuator_trntype == mujoco.mjtTrn.mjTRN_SITE):
        found.add("magnetic-torque")
    if np.linalg.norm(model.opt.gravity) > 0:
        found.add("gravity")
    contact_on = not (model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT)
    floors = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE]
    if floors:
        assert contact_on
        found.add("substrate")
    bodies = [g for g in range(model.ngeom) if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE]
    if contact_on and any(model.geom_contype[g] & model.geom_conaffinity[g] for g in bodies):
        found.add("cell-contact")
    if model.opt.density > 0 or model.opt.viscosity > 0 or np.any(model.geom_fluid[:, 0] > 0):
        found.add("fluid")
    if np.any(model.body_gravcomp > 0):
        found.add("buoyancy")
    if any(model.numeric(i).name == "magnetic_interaction" for i in range(model.nnumeric)):
        found.add("magnetic-interaction")  # applied from Python; the model carries its marker
    return found


def test_scene_catalog_covers_the_paper_1d_systems():
    for name in (
        "cantilever",
        "two-cell-s",
        "two-cell-a",
        "four-cell-sss",
        "four-cell-sas",
        "four-cell-asa",
        "eight-cell",
    ):
        assert name in SCENES


@pytest.mark.parametrize("name", SCENES)
def test_scene_builds_only_its_effects(name):
    scene = load_scene(name)
    built = build(scene, "fast")
    assert effects_in_model(built.model) == set(scene.effects) & set(KNOWN_EFFECTS)
    if not scene.has("substrate"):
        assert FLOOR_GEOM not in [built.model.geom(i).name for i in range(built.model.ngeom)]
    if not (scene.has("substrate") or scene.has("cell-contact")):
        assert built.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT


@pytest.mark.parametrize("name", SCENES)
def test_export_loads_and_steps_in_plain_mujoco(name, tmp_path):
    built = build(load_scene(name), "fast")
    path = tmp_path / f"{name}.xml"
    path.write_text(built.spec.to_xml())
    model = mujoco.MjModel.from_xml_path(str(path))
    assert (model.nbody, model.njnt, model.nu, model.ntendon) == (
        built.model.nbody,
        built.model.njnt,
        built.model.nu,
        built.model.ntendon,
    )
    data = mujoco.MjData(model)
    data.ctrl[:] = 0.01
    for _ in range(20):
        mujoco.mj_step(model, data)
    assert np.isfinite(data.qpos).all()


def test_user_scene_path_is_accepted(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text(
        '[structure]\ncells = 3\njoints = "S-A"\nsides = "+/-"\n[effects]\nnames = ["magnetic-torque"]\n'
    )
    scene = load_scene(str(p))
    assert scene.name == "mine" and scene.structure.n_cells == 3
    assert [j.kind for j in scene.structure.joints] == ["S", "A"]
    assert [j.side for j in scene.structure.joints] == [1, -1]


@pytest.mark.parametrize(
    "body, key",
    [
        ("[structure]\ncells = 0\n", "structure.cells"),
        ('[structure]\ncells = 3\njoints = "S-X"\n', "structure.joints"),
        ('[structure]\ncells = 3\nsides = "+/?"\n', "structure.sides"),
        ("[structure]\ncells = 2\n[structure.cell]\nlength_mm = -1\n", "structure.cell.length_mm"),
        ("[structure]\ncells = 2\n[structure.cell]\nlength_mm = nan\n", "structure.cell.length_mm"),
        ('[structure]\ncells = 2\n[structure.cell]\nmaterial = "gold"\n', "structure.material"),
        (
            '[structure]\ncells = 2\n[effects]\nnames = ["magnetic-torque", "telepathy"]\n',
            "effects.names",
        ),
        ('[structure]\ncells = 2\n[field]\naxes = ["q"]\n', "field.axes"),
        ('[structure]\ncells = 2\n[solver]\npreset = "ludicrous"\n', "solver.preset"),
        ('[structure]\ncells = 2\ncolour = "red"\n', "structure.colour"),
        ('[structure]\ncells = 2\n[arena]\nsupport = "floating"\n', "arena.support"),
    ],
)
def test_bad_scene_file_names_file_key_value(tmp_path, body, key):
    p = tmp_path / "bad.toml"
    p.write_text(body)
    with pytest.raises(SceneError) as e:
        load_scene(str(p))
    msg = str(e.value)
    assert str(p) in msg and key in msg and "allowed" in msg
    assert "\n" not in msg


def test_malformed_toml_and_unknown_scene(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[structure\ncells = ")
    with pytest.raises(SceneError, match="malformed TOML"):
        load_scene(str(p))
    with pytest.raises(SceneError, match=r"unknown scene 'nope'; allowed: .*cantilever"):
        load_scene("nope")


def test_lattice_bond_contact_key(tmp_path):
    """``[structure.lattice] bond_contact``: read from the scene file (metamaterial-packed
    states false), true where set; refused with one line on a spaced lattice."""
    from magbots.scene import resolve_scene_path

    text = resolve_scene_path("metamaterial-packed").read_text()
    assert load_scene("metamaterial-packed").structure.lattice.bond_contact is False
    p = tmp_path / "bonded.toml"
    p.write_text(text.replace("bond_contact = false", "bond_contact = true"))
    assert load_scene(str(p)).structure.lattice.bond_contact is True
    p.write_text(text.replace("bond_contact = false", "bond_contact = true")
                 .replace('spacing = "packed"', 'spacing = "spaced"').replace("ring_gap_mm = 0.1\n", ""))
    with pytest.raises(SceneError, match="bond_contact") as e:
        load_scene(str(p))
    assert "\n" not in str(e.value)
