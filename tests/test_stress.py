"""Hard cases that must stay numerically stable (issue 4, "Hard cases").

Each case checks: finite state, bounded energy, no MuJoCo warning (or the warning is
reported in the result, never swallowed), and that a static solve says whether it
converged. The energy bound: strain + kinetic energy can never exceed what the field can
do on the magnets, 2 sum |m| |B_max| per reversal of the field, plus gravity's work over the
chain's length; we allow that for a few reversals (damping removes the rest).
Fast presets and short runs keep the whole set within a few minutes on a shared 2-core box.

The magnetic couple is explicit in MuJoCo, and alone it is stable only under about
2 / omega_mag (``magnetic_dt_limit_s``), which every preset's timestep exceeds at the coil
limit; the builder's magnetic stabilizer (``magbots.physics.magnetic.add_stabilizer``, an
implicit damping of each segment's pitch) removes that limit, and the bang-bang and
square-wave cases below run at the presets' own timesteps. Known limits (reported; strict
xfails document them and flip when fixed): violent flight, where the field launches a chain
at hinge rates of 1e3-1e4 rad/s. MuJoCo's discrete, implicitfast and Euler integrators treat
the Coriolis and centrifugal forces explicitly: a free chain folding through itself at
125-190 mT (no cell contact) diverges at dt = 1e-4 s and stays finite at 5e-5 s. The
random-design and extreme-parameter cases therefore run their dynamics at ``safe_preset``
(dt <= SAFE_DT_S and <= a quarter of the magnetic limit).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from magbots.design import Cell, Film, Structure
from magbots.diagnostics import collect_warnings, reset_warnings, state_is_finite
from magbots.locomotion import DEFAULT_DAMPING_TIME_S, apply_joint_damping
from magbots.materials import Material, material_table
from magbots.measure import energies
from magbots.physics import BuiltModel, build
from magbots.scene import load_scene, scene_from_dict
from magbots.statics import StaticSolver

COIL_T = 0.2
DAMPING_TIME_S = DEFAULT_DAMPING_TIME_S  # the rollouts' elastomer loss time


def magnetic_dt_limit_s(scene, preset, field_T: float) -> float:
    """2 / omega_mag of the shortest segment: omega_mag^2 = 3 M B / (rho l^2) (a rigid
    segment pivoting about its end; the torque m x B is integrated explicitly)."""
    from magbots.materials import get_material
    from magbots.presets import get_preset

    p = get_preset(preset) if isinstance(preset, str) else preset
    worst = math.inf
    for cell in scene.structure.cells:
        if cell.magnetization is None or field_T == 0:
            continue
        l_min = cell.length_m / (p.segments_per_cell - 1) / 2.0
        rho = get_material(cell.material).density_kg_per_m3
        worst = min(worst, 2.0 * l_min * math.sqrt(rho / (3.0 * cell.magnetization_A_per_m * abs(field_T))))
    return worst


def safe_preset(scene, preset: str, field_T: float):
    """The preset with a timestep under every stability limit measured (1e-4 s, and a
    quarter of the magnetic limit); see the module comment."""
    from magbots.presets import get_preset

    p = get_preset(preset)
    return p.with_(timestep_s=min(p.timestep_s, SAFE_DT_S, 0.25 * magnetic_dt_limit_s(scene, p, field_T)))


#: Resolves the violent-flight cases hypothesis found (free chains at 125-190 mT, hinge
#: rates ~2e3 rad/s: finite at 5e-5 s, diverged at 1e-4 s), with a factor 2 to spare.
SAFE_DT_S = 2.5e-5


def _damp(built: BuiltModel) -> None:
    """The rollouts' hinge damping, with the preset's compensation of the discrete
    integrator's own damping (what every rollout and env runs)."""
    apply_joint_damping(built, DAMPING_TIME_S)


def _energy_budget_J(built: BuiltModel, field_T: float, reversals: int = 4) -> float:
    moments = sum(float(np.linalg.norm(s.moment_body_Am2)) for s in built.segments)
    mass = float(np.sum(built.model.body_mass))
    g = float(np.linalg.norm(built.model.opt.gravity))
    return reversals * 2.0 * moments * abs(field_T) + 2.0 * mass * g * built.scene.structure.length_m + 1e-9


def _mechanical_J(built: BuiltModel, data: mujoco.MjData) -> float:
    mujoco.mj_energyVel(built.model, data)
    e = energies(built, data)
    return e.strain_J + float(data.energy[1])


def _assert_healthy(built: BuiltModel, data: mujoco.MjData, field_T: float, what: str) -> None:
    assert state_is_finite(data), f"{what}: non-finite state"
    warnings = collect_warnings(data)
    assert not warnings, f"{what}: MuJoCo warned: {warnings}"
    energy = _mechanical_J(built, data)
    assert math.isfinite(energy)
    assert energy <= _energy_budget_J(built, field_T), f"{what}: energy {energy} J unbounded"


def _static_ok(built: BuiltModel, field_T: np.ndarray, what: str, require_finite: bool = True):
    """A static solve that says whether it converged. With ``require_finite=False`` a
    diverged relaxation is accepted only when the result reports it (converged False and
    a "non-finite state" warning): the known static-solver instability, see
    test_static_solver_stays_finite_on_a_free_two_cell_chain_at_125mT."""
    solver = StaticSolver(built)
    result = solver.solve(field_T)
    assert isinstance(result.converged, bool)
    if not state_is_finite(solver.data):
        assert not require_finite, f"{what}: static relaxation diverged: {result.warnings[:3]}"
        assert not result.converged and any("non-finite" in w for w in result.warnings), result.warnings
        return result, solver
    assert np.isfinite(result.residual), what
    # warnings are reported with the result: only the not-converged line may appear
    unexpected = [w for w in result.warnings if not w.startswith("static solve did not converge")]
    assert not unexpected, f"{what}: {unexpected}"
    assert result.converged == (not result.warnings), (
        f"{what}: converged={result.converged} {result.warnings}"
    )
    return result, solver


# ----------------------------------------------------------------------------- statics at the limit


@pytest.mark.parametrize("sign", [+1.0, -1.0])
def test_eight_cell_statics_at_200mT(sign):
    built = build(load_scene("eight-cell"), "fast")
    result, solver = _static_ok(built, np.array([0.0, 0.0, sign * COIL_T]), "eight-cell")
    assert result.converged, result.warnings
    e = energies(built, solver.data)
    assert 0.0 < e.strain_J <= _energy_budget_J(built, COIL_T, reversals=1)


@pytest.mark.parametrize("preset", ["fast", "accurate"])
@pytest.mark.parametrize(
    "field", [(0.0, 0.0, COIL_T), (0.0, 0.0, -COIL_T), (-COIL_T, 0.0, 0.0), (COIL_T * 0.6, 0.0, COIL_T * 0.8)]
)
def test_cantilever_statics_at_200mT(preset, field):
    built = build(load_scene("cantilever"), preset)
    result, solver = _static_ok(built, np.array(field), "cantilever")
    assert result.converged, result.warnings
    # at 200 mT the cantilever (load c L^2 / EI ~ 28) aligns its tip with the field
    seg = built.segments[-1]
    tangent = solver.data.xmat[seg.body_id].reshape(3, 3)[:, 0]
    direction = np.array(field) / np.linalg.norm(field)
    # anti-aligned (-x) too: the straight beam is an unstable balance the solver must leave
    assert tangent @ direction > 0.95


# ----------------------------------------------------------------------------- switching


def _bang_bang(scene_name: str, preset, field_T: float, steps: int, period: int = 1):
    built = build(load_scene(scene_name), preset)
    _damp(built)
    m, d = built.model, mujoco.MjData(built.model)
    reset_warnings(d)
    for i in range(steps):
        built.set_field(d, np.array([0.0, 0.0, field_T if (i // period) % 2 == 0 else -field_T]))
        mujoco.mj_step(m, d)
        if i % 250 == 0:
            assert state_is_finite(d), f"diverged at step {i}: {collect_warnings(d)[:4]}"
    _assert_healthy(built, d, field_T, f"bang-bang {field_T} T every {period} step(s)")


def test_bang_bang_at_the_coil_limit_every_physics_step_on_the_substrate():
    """200 mT flipped every physics step, 3000 steps at the fast preset's own 1 ms (over the
    explicit couple's limit, ~6e-4 s: stable only with the magnetic stabilizer)."""
    _bang_bang("eight-cell", "fast", COIL_T, 3000)


def test_bang_bang_at_the_coil_limit_below_the_magnetic_dt_limit():
    """200 mT flipped every 10 steps for 3000 steps at dt = 1e-4 s (under the limit)."""
    from magbots.presets import PRESETS

    _bang_bang("eight-cell", PRESETS["fast"].with_(timestep_s=1e-4), COIL_T, 3000, period=10)


def test_bang_bang_every_physics_step_at_paper_fields():
    """The paper's fields (10 mT) flipped every physics step, 4000 steps, eight-cell chain."""
    _bang_bang("eight-cell", "fast", 0.01, 4000)


def test_square_wave_at_the_coil_limit_on_the_substrate():
    """Full reversals each 20 ms (the chain has time to swing), 3 s on a four-cell chain."""
    _bang_bang("four-cell-sas", "fast", COIL_T, 3000, period=20)


def test_square_wave_at_the_coil_limit_on_the_substrate_accurate_preset():
    """The same at the accurate preset, 1.5 s. It launches the chain 0.2-0.8 m up with hinge
    rates near 1e4 rad/s; with the former elastomer loss time (3e-4 s) it diverged after
    0.3-0.9 s at dt = 1e-4-2.5e-4 s under every integrator tried, and was a strict xfail."""
    _bang_bang("four-cell-sas", "accurate", COIL_T, 6000, period=80)


def test_the_same_cases_diverge_without_the_magnetic_stabilizer():
    """The stabilizer is what keeps them finite: switched off (magnetic_damping = 0) the
    fast preset's 1 ms step is over the explicit couple's limit and the chain diverges."""
    from magbots.presets import PRESETS

    with pytest.raises(AssertionError, match=r"diverged|non-finite"):
        _bang_bang("eight-cell", PRESETS["fast"].with_(magnetic_damping=0.0), COIL_T, 3000)


def _square_wave_at_paper_fields(preset) -> None:
    from magbots.presets import get_preset

    p = get_preset(preset) if isinstance(preset, str) else preset
    steps = round(3.0 / p.timestep_s)
    _bang_bang("four-cell-sas", p, 0.03, steps, period=round(0.02 / p.timestep_s))


def test_square_wave_at_paper_fields_on_the_substrate_fast_preset():
    """+/-30 mT reversed each 20 ms for 3 s on a four-cell chain. It launches the chain
    (hinge rates of hundreds of rad/s); plain it diverged after 0.18 s, and with the
    stabilizer's onset at 1.0 after about 1 s: the fast preset's onset is 0.5."""
    _square_wave_at_paper_fields("fast")


def test_square_wave_at_paper_fields_fast_preset_needs_its_early_onset():
    from magbots.presets import get_preset

    with pytest.raises(AssertionError, match=r"diverged|non-finite"):
        _square_wave_at_paper_fields(get_preset("fast").with_(magnetic_damping_onset=1.0))


@pytest.mark.xfail(
    strict=True,
    reason="+/-30 mT square wave on the substrate at balanced (8 segments): the chain is thrown "
    "off the floor and tumbles in free flight at ~300 rad/s, and a hinge mode blows up within "
    "10 ms at 1.3 s; the same with beta = 4, 100 iterations or the implicit integrator; stays "
    "finite at dt = 2.5e-4 s; reported",
)
def test_square_wave_at_paper_fields_on_the_substrate_balanced_preset():
    _square_wave_at_paper_fields("balanced")


def test_square_wave_at_paper_fields_on_the_substrate_small_timestep():
    """The same at dt = 1e-4 s: 1 s, 50 reversals."""
    from magbots.presets import PRESETS

    _bang_bang("four-cell-sas", PRESETS["fast"].with_(timestep_s=1e-4), 0.03, 10_000, period=200)


def _env_ids() -> list[str]:
    try:
        import magbots.gym
    except ImportError:
        return []
    return list(magbots.gym.ENV_IDS)


@pytest.mark.parametrize("env_id", _env_ids() or ["<no envs>"])
def test_env_bang_bang_at_the_highest_switching_frequency(env_id):
    """The scene's maximum field (its coil limit, 200 mT), sign flipped every env step (the
    highest frequency an env allows; ideal coils, so |B| really reaches the limit), for 2000
    env steps through the Gymnasium API: the env never terminates as unstable. (Before the
    env engaged the magnetic stabilizer, the crawler diverged within 22 steps.)"""
    if env_id == "<no envs>":
        pytest.skip("magbots.gym is not available")
    import gymnasium as gym

    env = gym.make(env_id, preset="fast", frame_skip=2, coil_limit_mT=COIL_T * 1e3,
                   field_slew_mT_per_s=math.inf, disable_env_checker=True)
    try:
        env.reset(seed=0)
        high = env.action_space.high
        assert float(high[0]) == pytest.approx(COIL_T * 1e3)
        peak = 0.0
        for i in range(2000):
            action = (high if i % 2 == 0 else -high).astype(env.action_space.dtype)
            obs, reward, terminated, truncated, info = env.step(action)
            assert not terminated, f"{env_id}: step {i}: {info['sim_unstable']} {info['sim_warnings'][:2]}"
            assert info["sim_unstable"] is False
            assert np.all(np.isfinite(obs)) and math.isfinite(reward)
            peak = max(peak, float(np.max(np.abs(info["field_mT"]))))
            if truncated:  # the time limit, not a failure: a new episode
                env.reset()
        assert peak == pytest.approx(COIL_T * 1e3)
        assert state_is_finite(env.unwrapped.data)
    finally:
        env.close()


# ----------------------------------------------------------------------------- long rollout


def test_hundred_thousand_step_rollout_of_a_small_scene():
    built = build(load_scene("two-cell-a"), "fast")
    _damp(built)
    m, d = built.model, mujoco.MjData(built.model)
    reset_warnings(d)
    chunk = 1000
    dt = m.opt.timestep
    peak = 0.05
    for k in range(100):
        t = k * chunk * dt
        built.set_field(d, np.array([0.0, 0.0, peak * math.sin(2 * math.pi * 2.0 * t)]))
        mujoco.mj_step(m, d, nstep=chunk)
        assert state_is_finite(d), f"diverged after {(k + 1) * chunk} steps"
    assert d.time == pytest.approx(1e5 * dt, rel=1e-9)
    _assert_healthy(built, d, peak, "1e5-step rollout")
    # the chain stayed on the substrate (did not fly away or sink)
    z = d.xpos[[s.body_id for s in built.segments], 2]
    assert np.all(z > -2e-3) and np.all(z < 0.1)


# ----------------------------------------------------------------------------- extreme parameters


def _chain_scene(
    n_cells=4,
    joints="A",
    sides="+",
    film_thickness_mm=0.3,
    cell_length_mm=15.0,
    film_material="ecoflex-00-30",
    fold=None,
    effects=("magnetic-torque", "gravity", "substrate"),
):
    structure = {
        "cells": n_cells,
        "joints": joints,
        "sides": sides,
        "magnetization": "alternating",
        "cell": {"length_mm": cell_length_mm},
        "film": {"material": film_material, "thickness_mm": film_thickness_mm},
    }
    if fold is not None:
        structure["fold_stiffness_Nm_per_rad"] = fold
    return scene_from_dict(
        {
            "name": "stress",
            "structure": structure,
            "arena": {"support": "free"},
            "field": {"axes": ["z"]},
            "effects": {"names": list(effects)},
        }
    )


def _run_extreme(scene, field_T=0.05, steps=2000, what=""):
    """Dynamics at the fast preset's own timestep (1 ms: the magnetic stabilizer keeps the
    couple stable), then the static solve at the fast preset's own settings."""
    built = build(scene, "fast")
    _damp(built)
    m, d = built.model, mujoco.MjData(built.model)
    reset_warnings(d)
    built.set_field(d, np.array([0.0, 0.0, field_T]))
    mujoco.mj_step(m, d, nstep=steps)
    _assert_healthy(built, d, field_T, what)
    result, _ = _static_ok(build(scene, "fast"), np.array([0.0, 0.0, field_T]), what, require_finite=False)
    return result


@pytest.fixture
def ultrasoft_film(monkeypatch):
    """A film material 10^4 times softer than the cells (registered for this test only)."""
    cells = material_table()["magnetic-pdms-20"]
    soft = Material("ultrasoft-film", cells.shear_modulus_Pa * 1e-4, 1070.0, 0.0, "stress test")
    monkeypatch.setitem(material_table(), soft.name, soft)
    return soft


def test_film_ten_thousand_times_softer_than_cells(ultrasoft_film):
    from magbots.physics.joint_model import joint_defaults

    fold = float(joint_defaults()["asymmetric"]["fold_stiffness_Nm_per_rad"]) * 1e-4
    scene = _chain_scene(joints="S-A-S", film_material=ultrasoft_film.name, fold=fold)
    result = _run_extreme(scene, what="ultrasoft film")
    assert result.converged, result.warnings


@pytest.mark.parametrize("thickness_mm", [1e-3, 1e-2])
def test_very_thin_films(thickness_mm):
    scene = _chain_scene(joints="S-A-S", film_thickness_mm=thickness_mm)
    result = _run_extreme(scene, what=f"film {thickness_mm} mm")
    assert result.converged, result.warnings


@pytest.mark.parametrize("length_mm", [1.0, 3.0])
def test_very_short_cells(length_mm):
    scene = _chain_scene(cell_length_mm=length_mm, joints="A-S-A")
    result = _run_extreme(scene, what=f"cells {length_mm} mm")
    assert result.converged, result.warnings


def test_extreme_structure_built_directly():
    """The same extremes through the dataclasses (dataclasses.replace on a loaded scene)."""
    base = load_scene("four-cell-sss")
    cells = tuple(dataclasses.replace(c, length_m=2e-3, thickness_m=0.5e-3) for c in base.structure.cells)
    structure = Structure(cells=cells, joints=base.structure.joints, film=Film(thickness_m=5e-6))
    result = _run_extreme(dataclasses.replace(base, structure=structure), what="tiny cells, 5 um film")
    assert result.converged, result.warnings
    assert Cell().length_m == 15e-3  # the defaults are untouched


# ----------------------------------------------------------------------------- random designs

_magnetizations = st.sampled_from(["+x", "-x", "+z", "-z", "none"])


@st.composite
def designs(draw):
    n = draw(st.integers(2, 12))
    kinds = draw(st.lists(st.sampled_from("SA"), min_size=n - 1, max_size=n - 1))
    sides = draw(st.lists(st.sampled_from("+-"), min_size=n - 1, max_size=n - 1))
    mags = draw(st.lists(_magnetizations, min_size=n, max_size=n))
    if all(m == "none" for m in mags):
        mags[draw(st.integers(0, n - 1))] = "+x"
    axes = draw(st.sampled_from([["z"], ["x", "z"]]))
    bz = draw(st.floats(-COIL_T, COIL_T, allow_nan=False))
    bx = draw(st.floats(-COIL_T, COIL_T, allow_nan=False)) if "x" in axes else 0.0
    scale = min(1.0, COIL_T / max(math.hypot(bx, bz), 1e-12))  # within the coil limit
    substrate = draw(st.booleans())
    effects = ["magnetic-torque"] + (["gravity", "substrate"] if substrate else [])
    raw = {
        "name": "random",
        "structure": {"cells": n, "joints": "-".join(kinds), "sides": "/".join(sides), "magnetization": mags},
        "arena": {"support": "free"},
        "field": {"axes": axes},
        "effects": {"names": effects},
    }
    return raw, np.array([bx * scale, 0.0, bz * scale])


def _random(n: int, joints: str, sides: str, magnetization: list[str]) -> dict:
    return {
        "name": "random",
        "structure": {"cells": n, "joints": joints, "sides": sides, "magnetization": magnetization},
        "arena": {"support": "free"},
        "field": {"axes": ["z"]},
        "effects": {"names": ["magnetic-torque"]},
    }


#: Designs hypothesis found diverging at dt = 1e-4 s (violent flight, see SAFE_DT_S).
_FOUND = [
    (_random(10, "S-S-S-S-S-S-S-S-S", "+/+/+/+/+/+/+/+/+",
             ["+z", "+x", "-x", "+x", "none", "-z", "-x", "+x", "-x", "+x"]), np.array([0.0, 0.0, 0.125])),
    (_random(12, "S-S-S-S-S-S-S-S-S-S-S", "+/+/+/+/+/-/+/+/+/-/-",
             ["+x", "-x", "+z", "-z", "-x", "+x", "none", "-x", "-x", "+x", "-z", "+x"]),
     np.array([0.0, 0.0, 0.1875])),
]

RANDOM_DESIGN_DURATION_S = 0.05


@settings(max_examples=12, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(designs())
@example(_FOUND[0])
@example(_FOUND[1])
def test_random_designs_build_run_and_stay_finite(design):
    raw, field = design
    scene = scene_from_dict(raw)
    preset = safe_preset(scene, "fast", float(np.linalg.norm(field)))
    built = build(scene, preset)
    _damp(built)
    m, d = built.model, mujoco.MjData(built.model)
    reset_warnings(d)
    built.set_field(d, field)
    steps = round(RANDOM_DESIGN_DURATION_S / preset.timestep_s)
    for _ in range(10):
        mujoco.mj_step(m, d, nstep=steps // 10)
        assert state_is_finite(d), raw
    _assert_healthy(built, d, float(np.linalg.norm(field)), str(raw))
    solver = StaticSolver(build(scene, "fast"))
    result = solver.solve(field, max_steps=3000)
    assert isinstance(result.converged, bool)
    if not result.converged:  # said, not hidden
        assert any("did not converge" in w or "non-finite" in w for w in result.warnings), result.warnings
    else:
        assert state_is_finite(solver.data), raw


def test_static_solver_stays_finite_on_a_free_two_cell_chain_at_125mT():
    """Found by hypothesis: the relaxation step was above the explicit magnetic-torque
    stability limit at strong fields; StaticSolver now caps it (stable_timestep_s)."""
    scene = scene_from_dict(
        {
            "name": "random",
            "structure": {"cells": 2, "joints": "S", "sides": "+", "magnetization": ["+x", "+x"]},
            "arena": {"support": "free"},
            "field": {"axes": ["z"]},
            "effects": {"names": ["magnetic-torque"]},
        }
    )
    solver = StaticSolver(build(scene, "fast"))
    result = solver.solve(np.array([0.0, 0.0, 0.125]))
    assert state_is_finite(solver.data) and result.converged, result.warnings[:3]
