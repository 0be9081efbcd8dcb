"""The joint model is selectable (issue 9): "fe" (assets/joints.toml, the default, derived
from the FE reference), "fitted" (assets/joints-fitted.toml, the former default, which the
calibration record pins) or a joints TOML path, through Structure.joint_model, the scene
key ``[structure] joint_model``, the API's ``joints=`` and the CLI's ``--joints``.

What this protects: the default is the FE-derived file; the option really reaches
the compiled model's springs (read back from MuJoCo, against the numbers of the files read
here independently); bad names and bad files fail with one clear error."""

from __future__ import annotations

import json
import tomllib

import pytest

import magbots
from magbots.cli import main
from magbots.materials import ASSETS_DIR
from magbots.physics import build
from magbots.scene import SceneError, load_scene


def _file(name: str) -> dict:
    with (ASSETS_DIR / name).open("rb") as f:
        return tomllib.load(f)


FITTED_A = float(_file("joints-fitted.toml")["asymmetric"]["fold_stiffness_Nm_per_rad"])
FE_A = float(_file("joints.toml")["asymmetric"]["fold_stiffness_Nm_per_rad"])


def _film_stiffness(scene) -> list[float]:
    """The film hinges' spring stiffness of the compiled model (N m/rad), joint by joint."""
    built = build(scene, "fast")
    m = built.model
    return [float(m.jnt_stiffness[m.dof_jntid[s.index]]) for s in built.film_springs]


def test_the_two_files_differ_where_the_fe_derived_a_new_number():
    """Control: otherwise every test below could pass with the option ignored."""
    assert FE_A < 0.5 * FITTED_A


#: The scenes that pin the fitted joints, each with its reason in its file (the crawlers: their
#: locomotion was fitted with them, docs/fidelity.md).
PINNED_FITTED = {"crawler", "dual-crawler"}


def test_every_other_scene_uses_the_fe_derived_default():
    from magbots.physics.joint_model import DEFAULT_JOINT_MODEL
    from magbots.scene import scene_names

    assert DEFAULT_JOINT_MODEL == "fe"
    for name in scene_names():
        expected = "fitted" if name in PINNED_FITTED else "fe"
        assert load_scene(name).structure.joint_model == expected, name


def test_default_is_the_fe_derived_model():
    scene = load_scene("eight-cell")
    assert scene.structure.joint_model == "fe"
    kinds = [j.kind for j in scene.structure.joints]
    springs = _film_stiffness(scene)
    a = [k for kind, k in zip(kinds, springs, strict=True) if kind == "A"]
    assert a and all(k == pytest.approx(FE_A, rel=1e-12) for k in a)


def test_fe_option_reaches_the_compiled_springs():
    fitted, fe = magbots.with_joint_model("four-cell-sas", "fitted"), load_scene("four-cell-sas")
    assert fe.structure.joint_model == "fe"
    kinds = [j.kind for j in fe.structure.joints]
    for kind, k_fit, k_fe in zip(kinds, _film_stiffness(fitted), _film_stiffness(fe), strict=True):
        if kind == "A":
            assert k_fit == pytest.approx(FITTED_A, rel=1e-12)
            assert k_fe == pytest.approx(FE_A, rel=1e-12)
        else:  # both files give the S joint the film-bending law: same spring
            assert k_fe == pytest.approx(k_fit, rel=1e-12)


def test_a_joints_file_path_and_the_scene_key(tmp_path):
    """A user's file (scene key, relative to the scene's folder) sets the A fold spring."""
    text = (ASSETS_DIR / "joints.toml").read_text().replace(
        "fold_stiffness_Nm_per_rad = 1.0e-5",
        "fold_stiffness_Nm_per_rad = 3.0e-5",
    )
    assert "3.0e-5" in text
    (tmp_path / "mine.toml").write_text(text)
    scene_file = tmp_path / "pair.toml"
    scene_file.write_text(
        '[structure]\ncells = 2\njoints = "A"\nsides = "+"\njoint_model = "mine.toml"\n'
        '[effects]\nnames = ["magnetic-torque"]\n'
    )
    scene = load_scene(scene_file)
    assert _film_stiffness(scene) == [pytest.approx(3.0e-5, rel=1e-12)]
    assert _film_stiffness(magbots.with_joint_model(scene, "fitted")) == [pytest.approx(FITTED_A, rel=1e-12)]


def test_bad_joint_models_fail_clearly(tmp_path):
    with pytest.raises(magbots.InputError, match=r"joints = 'nope'.*'fe' or 'fitted'"):
        magbots.with_joint_model("crawler", "nope")
    partial = tmp_path / "partial.toml"
    partial.write_text("[asymmetric]\nfold_stiffness_Nm_per_rad = 1e-5\n")
    with pytest.raises(magbots.InputError, match=r"\[asymmetric\] block_stiffness_Nm_per_rad"):
        magbots.with_joint_model("crawler", str(partial))
    scene_file = tmp_path / "s.toml"
    scene_file.write_text('[structure]\ncells = 2\njoint_model = "missing.toml"\n')
    with pytest.raises(SceneError, match=r"structure\.joint_model"):
        load_scene(scene_file)


def test_cli_joints_option(capsys):
    """``magbots static --joints fitted`` answers with the fitted joints, the default with the
    FE-derived ones (the eight-cell zigzag at +10 mT folds its A joints: the softer FE fold
    folds it further), and a bad name exits 2 with one error line."""
    out = {}
    for extra in ([], ["--joints", "fitted"], ["--joints", "fe"]):
        assert main(["static", "eight-cell", "--field-mt", "10", "--preset", "fast", "--json", *extra]) == 0
        out[" ".join(extra)] = json.loads(capsys.readouterr().out)["amplitude_mm"]
    assert out[""] == out["--joints fe"]
    assert out[""] > 1.3 * out["--joints fitted"]
    rc = main(["crawl", "crawler", "--peak-mt", "28", "--cycles", "1", "--joints", "nope"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "joints = 'nope'" in err


def test_optional_s_joint_stop_keys(tmp_path):
    """A joints file may move the S joint's outside stop (``outside_stop_deg``) and give the
    S joint its own stop stiffness (joints.toml does, from the FE curve); the fitted file
    has neither, so its geometric stop (2 atan(g / (2 T_c + T_f)) = 50 deg) stands."""
    import math

    from magbots.design import Cell, Film, Joint
    from magbots.physics.joint_model import resolve_joint

    cell, film, joint = Cell(), Film(), Joint(kind="S", side=1)
    fitted = resolve_joint(joint, cell, cell, film, "fitted")
    assert "outside_stop_deg" not in _file("joints-fitted.toml")["symmetric"]
    assert fitted.free_range_rad[0] == pytest.approx(-2 * math.atan(2e-3 / 4.3e-3), rel=1e-12)
    text = (ASSETS_DIR / "joints-fitted.toml").read_text().replace(
        'fold_stiffness_Nm_per_rad = "film-bending"',
        'fold_stiffness_Nm_per_rad = "film-bending"\n'
        "outside_stop_deg = 90\nblock_stiffness_Nm_per_rad = 2e-4",
    )
    mine = tmp_path / "mine.toml"
    mine.write_text(text)
    r = resolve_joint(joint, cell, cell, film, str(mine))
    assert r.free_range_rad[0] == pytest.approx(-math.pi / 2, rel=1e-12)
    assert r.free_range_rad[1] == pytest.approx(fitted.free_range_rad[1], rel=1e-12)
    assert r.block_stiffness_Nm_per_rad == 2e-4
    a = resolve_joint(Joint(kind="A", side=1), cell, cell, film, str(mine))  # A keeps its own stop
    assert a.block_stiffness_Nm_per_rad == fitted.block_stiffness_Nm_per_rad
    mine.write_text(text.replace("outside_stop_deg = 90", "outside_stop_deg = 200"))
    from magbots.physics.joint_model import _load

    _load.cache_clear()
    with pytest.raises(magbots.InputError, match="outside_stop_deg"):
        resolve_joint(joint, cell, cell, film, str(mine))


def test_fe_s_stop_only_at_the_gap_it_was_measured_on():
    """joints.toml's outside stop was measured at its own 2 mm gap: an S joint with
    another gap (the swimmer control's 0.01 mm legs) keeps the geometric stop."""
    import math

    from magbots.design import Cell, Film, Joint
    from magbots.physics.joint_model import resolve_joint

    cell, film = Cell(), Film()
    fe = _file("joints.toml")["symmetric"]
    std = resolve_joint(Joint(kind="S", side=1), cell, cell, film, "fe")
    assert std.free_range_rad[0] == pytest.approx(-math.radians(fe["outside_stop_deg"]), rel=1e-12)
    assert std.block_stiffness_Nm_per_rad == fe["block_stiffness_Nm_per_rad"]
    tight = resolve_joint(Joint(kind="S", side=1, gap_m=1e-5), cell, cell, film, "fe")
    assert tight.free_range_rad[0] == pytest.approx(-2 * math.atan(1e-5 / 4.3e-3), rel=1e-12)


def test_sss_is_a_near_mirror_image_with_the_fe_joints():
    """SPEC 2.1's near mirror image (M under +B, W under -B, amplitudes within 20 %), which
    the fitted model misses (tests/test_statics.py's strict xfail: 1.55x), holds with the FE
    joints: their S outside stop (82 deg, from the FE curve) lets the M's outer joints fold
    as the FE's do (FE: 14.5 / 15.1 mm)."""
    amp, modes = {}, {}
    for b in (10.0, -10.0):
        p = magbots.static("four-cell-sss", field_mT=b, joints="fe")
        assert p.converged
        amp[b], modes[b] = p.amplitude_mm, p.mode
    assert modes == {10.0: "M", -10.0: "W"}
    assert amp[10.0] / amp[-10.0] == pytest.approx(1.0, rel=0.2)
    fitted = magbots.static("four-cell-sss", field_mT=10.0, joints="fitted").amplitude_mm
    assert fitted / amp[-10.0] < 0.8  # control: the fitted model is not (the xfail's case)


def test_sweep_and_stiffness_take_the_joints_option(capsys):
    """``magbots sweep`` and ``magbots stiffness`` take ``--joints`` too: the ring-outside star
    at -10 mT closes further with the FE joints (area ratio 0.38 against 0.61 fitted) and is
    far softer (1.1 against 5.9 kPa); a bad name exits 2 with one line."""
    areas, stiff = {}, {}
    for joints in ("fe", "fitted"):
        assert main(["sweep", "ring-outside", "--from-mt", "0", "--to-mt", "-10", "--steps", "1",
                     "--joints", joints, "--json"]) == 0
        areas[joints] = json.loads(capsys.readouterr().out)["points"][-1]["area_ratio"]
        assert main(["stiffness", "ring-outside", "--field-mt", "-10", "--joints", joints, "--json"]) == 0
        stiff[joints] = json.loads(capsys.readouterr().out)["effective_stiffness_kPa"]
    assert areas["fe"] == pytest.approx(0.384, abs=0.01) and areas["fitted"] == pytest.approx(0.608, abs=0.01)
    assert stiff["fitted"] > 4 * stiff["fe"]
    rc = main(["stiffness", "ring-outside", "--field-mt", "-10", "--joints", "nope"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "joints = 'nope'" in err
