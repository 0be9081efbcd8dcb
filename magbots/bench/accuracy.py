"""Accuracy against cost: sweeps of discretization, timestep, integrator and solver settings on
reference problems, and the presets picked from the Pareto front.

Problems (each row names its ``problem``):
- ``cantilever-small`` (statics): the clamped magnetic cell at 0.1 mT against Euler-Bernoulli
  (``theory.cantilever_small_deflection`` with the builder's bilayer EI); error = the larger
  relative error of tip angle and tip deflection.
- ``cantilever-large`` (statics): 50 mT (tip angle 1.33 rad) against the exact elastica
  (``theory.cantilever_large_deflection``); error = the larger relative error of tip angle
  and tip deflection.
- ``cantilever-dynamic``: the same cantilever driven from flat by a ramped 20 mT field for
  100 ms (a lightly damped large-amplitude swing, about two periods); error =
  max |theta_tip(t) - theta_ref(t)| / max |theta_ref| sampled every 1 ms, against a reference
  from the implicit integrator at dt = 4e-6 s (far below its stability limit; halving it
  changes the reference by < 1e-4) Richardson-extrapolated from 12 and 24 segments per cell
  (the hinge chain converges at second order). The field ramps smoothly (raised cosine,
  10 ms) to 20 mT (a 0.95 rad static tip angle), and every hinge carries the rollouts'
  viscoelastic damping b = k tau (``locomotion.DEFAULT_DAMPING_TIME_S``).
- ``eight-cell`` (statics): the eight-cell chain on the substrate at +10 and -10 mT against a
  converged reference (24 segments per cell, shape tolerance 1e-5 rad); error = the largest
  relative error of deformation amplitude and total strain energy. The -10 mT sinusoid's
  amplitude is set by how high its free end lifts, which depends on which box corners touch
  the floor: it scatters by a few 0.1 % between 16, 20 and 24 segments per cell instead of
  converging smoothly (and by 1.2-1.5 % at 8 and 12). A 20-segment solve is compared with
  the reference and the difference reported as the reference's own uncertainty. (Loading in
  ten increments instead of one step changes no value by more than 0.01 %: the friction's
  path dependence is not what limits it.)
- ``crawler`` (dynamics, when ``magbots.locomotion`` and a crawler scene exist): the
  crawler's steady-state strain per cycle (28 mT, 1 Hz; the mean of cycles 2-5 of a run from
  rest) against a reference at 16 segments per cell and dt = 3.125e-5 s (two runs whose fields
  differ by 1e-6 relative, to show any sensitivity), checked against 24 segments at 6.25e-5 s
  (their difference is the reference's own uncertainty). Rows: the presets and balanced at
  1/2, 1/4, 1/8 of its timestep. It needs the elastomer loss time of 6e-4 s: at 3e-4 s the
  fine-step gait is chaotic and has no reference (locomotion.DEFAULT_DAMPING_TIME_S).

Output: ``rows`` (every setting) and ``preset_rows``: one ``{problem, preset, error,
wall_s_per_sim_s, cost_kind}`` per problem and shipped preset, for scripts.

Cost: ``wall_s_per_sim_s`` is wall time per simulated second for dynamics rows; for statics
rows (``cost_kind = "static_solve_wall_s"``) it is the wall time of one static solve, say so
wherever it is quoted. Times are the best of a few repeats (the machine is shared).

Presets are picked from candidates (segments per cell, static shape tolerance, timestep,
integrator): a candidate's error (the targets' error) is the worst over the static reference
problems (cantilever small and large deflection, eight-cell chain); its dynamic trajectory
error (cantilever-dynamic) is reported beside it, not folded in. Under ``discrete`` that error
is mostly the integrator's own damping (a loss time of about h on the slow modes), which
``Preset.damping_compensation`` takes back out of the hinges' b = k tau; the dynamic rows
sweep it (COMPENSATIONS) and candidates under ``discrete`` use f = 1 (docs/dynamics.md).
Cost: the eight-cell chain's dynamics, wall s per
simulated s (the model locomotion runs on; a candidate whose probe diverges is dropped).
``accurate`` = the cheapest candidate under 0.5 %, ``balanced`` under 2 %, ``fast`` under
10 % and at most a tenth of accurate's cost.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from magbots import theory
from magbots.bench import best_wall_s, format_table
from magbots.diagnostics import state_is_finite
from magbots.measure import amplitude_m, centerline, energies
from magbots.physics import BuiltModel, build
from magbots.physics.builder import cell_bending_stiffness
from magbots.presets import PRESETS, Preset
from magbots.scene import Scene, load_scene, scene_names
from magbots.statics import StaticSolver

SMALL_FIELD_T = 1e-4
LARGE_FIELD_T = 0.05
DYNAMIC_FIELD_T = 0.02
DYNAMIC_RAMP_S = 0.01
DYNAMIC_DURATION_S = 0.1
DYNAMIC_SAMPLE_S = 1e-3
REFERENCE_SEGMENTS = (12, 24)
REFERENCE_TIMESTEP_S = 4e-6
try:  # the rollouts' elastomer damping, b = k tau on every hinge
    from magbots.locomotion import DEFAULT_DAMPING_TIME_S as DAMPING_TIME_S
except ImportError:  # pragma: no cover - locomotion lands separately
    DAMPING_TIME_S = 6e-4
EIGHT_CELL_FIELDS_T = (0.01, -0.01)
EIGHT_CELL_REFERENCE_SEGMENTS = 24
#: A second, coarser reference: how much the converged answer itself still moves (the -10 mT
#: sinusoid's free end lifts by an amount that depends on which box corners touch, so its
#: amplitude scatters by a few 0.1 % from n = 16 to 24 instead of converging smoothly).
EIGHT_CELL_CHECK_SEGMENTS = 20
#: The reference's shape tolerance: 5x tighter than accurate's (accurate's own 5e-5 moves the
#: n = 16 reference by 0.33 %).
EIGHT_CELL_REFERENCE_TOLERANCE_RAD = 1e-5
EIGHT_CELL_TOLERANCES_RAD = (2e-4, 5e-5)

SEGMENTS = (3, 4, 6, 8, 12, 16)
TIMESTEPS = (1e-3, 5e-4, 2.5e-4, 1e-4)
INTEGRATORS = ("discrete", "implicitfast", "Euler", "RK4")
EIGHT_CELL_SEGMENTS = (3, 4, 6, 8, 12, 16)
SOLVERS = ("Newton", "CG", "PGS")
#: The discrete integrator's damping compensation (Preset.damping_compensation) swept on the
#: dynamic cantilever.
COMPENSATIONS = (0.0, 1.0)

TARGETS = {"accurate": 5e-3, "balanced": 2e-2, "fast": 1e-1}
FAST_COST_RATIO = 10.0

PROGRESS: Callable[[str], None] = lambda _msg: None  # noqa: E731


def _settings(preset: Preset) -> dict:
    return {
        "segments_per_cell": preset.segments_per_cell,
        "timestep_s": preset.timestep_s,
        "integrator": preset.integrator,
        "solver": preset.solver,
        "iterations": preset.iterations,
        "static_tolerance": preset.static_tolerance,
        "static_shape_tolerance_rad": preset.static_shape_tolerance_rad,
        "magnetic_damping": preset.magnetic_damping,
        "magnetic_damping_onset": preset.magnetic_damping_onset,
        "damping_compensation": preset.damping_compensation,
    }


def preset_name_of(preset: Preset, keys: tuple[str, ...]) -> str | None:
    """The shipped preset whose settings equal ``preset``'s on ``keys`` (None if none)."""
    mine = _settings(preset)
    for name, p in PRESETS.items():
        theirs = _settings(p)
        if all(mine[k] == theirs[k] for k in keys):
            return name
    return None


STATIC_KEYS = ("segments_per_cell", "solver", "iterations", "static_tolerance", "static_shape_tolerance_rad")
#: What a dynamics row depends on (the magnetic stabilizer's gain and onset change the
#: trajectory; statics switch the stabilizer off).
DYNAMIC_KEYS = (
    "segments_per_cell",
    "timestep_s",
    "integrator",
    "solver",
    "iterations",
    "magnetic_damping",
    "magnetic_damping_onset",
    "damping_compensation",
)
#: What a candidate's dynamic error and cost are matched on.
CANDIDATE_DYNAMIC_KEYS = (
    "segments_per_cell",
    "timestep_s",
    "integrator",
    "magnetic_damping",
    "magnetic_damping_onset",
    "damping_compensation",
)


# ----------------------------------------------------------------------------- cantilever


def cantilever_beam(scene: Scene) -> tuple[float, float, float]:
    """(L, EI, c per tesla) of the cantilever cell."""
    cell = scene.structure.cells[0]
    ei = cell_bending_stiffness(cell, scene.structure)
    return cell.length_m, ei, cell.magnetization_A_per_m * cell.width_m * cell.thickness_m


def tip(built: BuiltModel, data: mujoco.MjData) -> tuple[float, np.ndarray]:
    """(tip tangent angle from +x, tip point) of the last segment."""
    seg = built.segments[-1]
    ex = data.xmat[seg.body_id].reshape(3, 3)[:, 0]
    return math.atan2(ex[2], ex[0]), data.xpos[seg.body_id] + ex * seg.length_m


def _timed_solve(built: BuiltModel, field_T: np.ndarray, repeats: int = 3):
    solver = StaticSolver(built)
    best, result = math.inf, None
    for _ in range(repeats):
        solver.reset()
        result = solver.solve(field_T)
        best = min(best, result.wall_s)
    return solver, result, best


def cantilever_static_rows(scene: Scene, presets: list[Preset]) -> list[dict]:
    length, ei, c = cantilever_beam(scene)
    theta_s, w_s = theory.cantilever_small_deflection(c * SMALL_FIELD_T, length, ei)
    exact = theory.cantilever_large_deflection(c * LARGE_FIELD_T, length, ei)
    rows = []
    for p in presets:
        built = build(scene, p)
        for problem, b, ref_theta, ref_z in (
            ("cantilever-small", SMALL_FIELD_T, theta_s, w_s),
            ("cantilever-large", LARGE_FIELD_T, exact.tip_angle_rad, exact.tip_z),
        ):
            solver, result, wall = _timed_solve(built, np.array([0.0, 0.0, b]))
            angle, point = tip(built, solver.data)
            err = max(abs(angle / ref_theta - 1.0), abs(point[2] / ref_z - 1.0))
            rows.append(
                {
                    "problem": problem,
                    "preset": preset_name_of(p, STATIC_KEYS),
                    "error": err if result.converged else None,
                    "wall_s_per_sim_s": wall,
                    "cost_kind": "static_solve_wall_s",
                    "converged": result.converged,
                    "static_steps": result.steps,
                    **_settings(p),
                }
            )
    return rows


def _ramp_field_T(t_s: float) -> float:
    """The dynamic problem's field: a raised-cosine ramp to DYNAMIC_FIELD_T over
    DYNAMIC_RAMP_S, then held (the coils' fields are smooth)."""
    if t_s >= DYNAMIC_RAMP_S:
        return DYNAMIC_FIELD_T
    return DYNAMIC_FIELD_T * 0.5 * (1.0 - math.cos(math.pi * t_s / DYNAMIC_RAMP_S))


def _cantilever_trajectory(scene: Scene, preset: Preset) -> tuple[np.ndarray | None, float]:
    """Tip angle every DYNAMIC_SAMPLE_S under the ramped field, with the rollouts'
    viscoelastic joint damping; (None, wall) if it diverged. The field is held over each
    sample interval (as a rollout's control step holds it)."""
    built = build(scene, preset)
    m = built.model
    tau = preset.hinge_damping_time_s(DAMPING_TIME_S)  # the preset's damping compensation
    for s in built.film_springs + built.cell_springs:
        m.dof_damping[s.index] = s.stiffness_Nm_per_rad * tau
    d = mujoco.MjData(m)
    per_sample = round(DYNAMIC_SAMPLE_S / m.opt.timestep)
    n_samples = round(DYNAMIC_DURATION_S / DYNAMIC_SAMPLE_S)
    fields = [_ramp_field_T((i + 0.5) * DYNAMIC_SAMPLE_S) for i in range(n_samples)]

    def run() -> np.ndarray | None:
        mujoco.mj_resetData(m, d)
        out = np.empty(n_samples)
        for i in range(n_samples):
            built.set_field(d, np.array([0.0, 0.0, fields[i]]))
            mujoco.mj_step(m, d, nstep=per_sample)
            if not state_is_finite(d):
                return None
            mujoco.mj_kinematics(m, d)
            out[i] = tip(built, d)[0]
        return out

    result = [None]
    wall = best_wall_s(lambda: result.__setitem__(0, run()), repeats=2)
    return result[0], wall


def cantilever_dynamic_reference(scene: Scene) -> np.ndarray:
    """Richardson extrapolation in the hinge spacing (second order) of two fine chains,
    each integrated with implicit damping at a timestep far below their stability limit."""
    ref = PRESETS["accurate"].with_(integrator="implicit", timestep_s=REFERENCE_TIMESTEP_S)
    n1, n2 = REFERENCE_SEGMENTS
    coarse, _ = _cantilever_trajectory(scene, ref.with_(segments_per_cell=n1))
    fine, _ = _cantilever_trajectory(scene, ref.with_(segments_per_cell=n2))
    if coarse is None or fine is None:
        raise RuntimeError("the dynamic reference diverged")
    ratio = ((n2 - 1) / (n1 - 1)) ** 2
    return fine + (fine - coarse) / (ratio - 1.0)


def cantilever_dynamic_rows(scene: Scene, presets: list[Preset], reference: np.ndarray) -> list[dict]:
    rows = []
    scale = float(np.max(np.abs(reference)))
    for p in presets:
        traj, wall = _cantilever_trajectory(scene, p)
        err = None if traj is None else float(np.max(np.abs(traj - reference))) / scale
        rows.append(
            {
                "problem": "cantilever-dynamic",
                "preset": preset_name_of(p, DYNAMIC_KEYS),
                "error": err,
                "wall_s_per_sim_s": wall / DYNAMIC_DURATION_S,
                "cost_kind": "wall_s_per_sim_s",
                "stable": traj is not None,
                **_settings(p),
            }
        )
    return rows


# ----------------------------------------------------------------------------- eight-cell


def _eight_cell_measures(scene: Scene, preset: Preset) -> tuple[list[float], float, bool]:
    """[amplitude, strain energy] at each field, total solve wall time, all converged."""
    built = build(scene, preset)
    solver = StaticSolver(built)
    values, wall, ok = [], 0.0, True
    for b in EIGHT_CELL_FIELDS_T:
        solver.reset()
        r = solver.solve(np.array([0.0, 0.0, b]))
        wall += r.wall_s
        ok = ok and r.converged
        values += [amplitude_m(centerline(built, solver.data)), energies(built, solver.data).strain_J]
    return values, wall, ok


def eight_cell_reference(scene: Scene, segments: int = EIGHT_CELL_REFERENCE_SEGMENTS) -> list[float]:
    """[amplitude, strain energy] at +10 and -10 mT, n segments, the reference tolerance."""
    ref_preset = PRESETS["accurate"].with_(
        segments_per_cell=segments,
        static_shape_tolerance_rad=EIGHT_CELL_REFERENCE_TOLERANCE_RAD,
        static_max_steps=400_000,
    )
    PROGRESS(f"eight-cell reference ({segments} segments per cell)")
    ref, _, _ = _eight_cell_measures(scene, ref_preset)
    return ref


def eight_cell_rows(scene: Scene, presets: list[Preset], ref: list[float] | None = None) -> list[dict]:
    if ref is None:
        ref = eight_cell_reference(scene)
    rows = []
    for p in presets:
        PROGRESS(f"eight-cell {p.segments_per_cell} segments, solver {p.solver}")
        vals, wall, ok = _eight_cell_measures(scene, p)
        err = max(abs(v / r - 1.0) for v, r in zip(vals, ref, strict=True))
        rows.append(
            {
                "problem": "eight-cell",
                "preset": preset_name_of(p, STATIC_KEYS),
                "error": err,
                "wall_s_per_sim_s": wall / len(EIGHT_CELL_FIELDS_T),
                "cost_kind": "static_solve_wall_s",
                "converged": ok,
                **_settings(p),
            }
        )
    return rows


def eight_cell_step_cost(scene: Scene, preset: Preset, steps: int = 200) -> float:
    """Wall s per simulated s of the eight-cell chain's dynamics (folding under 10 mT on the
    substrate), from the per-step cost."""
    built = build(scene, preset)
    m = built.model
    d = mujoco.MjData(m)
    built.set_field(d, np.array([0.0, 0.0, 0.01]))
    mujoco.mj_step(m, d, nstep=20)
    per_step = best_wall_s(lambda: mujoco.mj_step(m, d, nstep=steps), repeats=3) / steps
    if not state_is_finite(d):
        return math.inf
    return per_step / m.opt.timestep


# ----------------------------------------------------------------------------- crawler


#: The crawler reference: fine enough in time that the discrete integrator's numerical
#: damping no longer shapes the gait, and an ensemble of runs whose peak fields differ by 1e-6
#: relative, so that any sensitivity to tiny changes shows (the standard error of the mean and
#: the spread of the runs' first cycles). At the former loss time (3e-4 s) the gait was
#: chaotic below dt ~ 1e-4 s and no reference existed; see locomotion.DEFAULT_DAMPING_TIME_S.
CRAWLER_REFERENCE_SEGMENTS = 16
CRAWLER_REFERENCE_TIMESTEP_S = 3.125e-5
CRAWLER_REFERENCE_RUNS = 2
#: A second fine discretization: how far the reference itself still is from converged.
CRAWLER_CHECK_SEGMENTS = 24
CRAWLER_CHECK_TIMESTEP_S = 6.25e-5
#: Cycles per run; the first starts from rest, the rest are the steady-state samples.
CRAWLER_CYCLES = 5
CRAWLER_PERTURBATION = 1e-6
CRAWLER_PEAK_MT = 28.0
CRAWLER_FREQUENCY_HZ = 1.0
#: Extra crawler rows: the balanced discretization at these fractions of its timestep.
CRAWLER_TIMESTEP_DIVISORS = (2, 4, 8)


def crawler_steady_strains(scene: Scene, preset: Preset, peak_mT: float = CRAWLER_PEAK_MT) -> list[float]:
    """The strain of each steady-state cycle (cycles 2..CRAWLER_CYCLES) of one crawler run."""
    from magbots.locomotion import crawl

    r = crawl(scene, peak_mT=peak_mT, cycles=CRAWLER_CYCLES, frequency_hz=CRAWLER_FREQUENCY_HZ, preset=preset)
    if not r["completed"]:
        raise RuntimeError("; ".join(r["warnings"]) or "the run did not complete")
    return r["strain_each_cycle"][1:]


def crawler_reference(
    scene: Scene,
    segments: int = CRAWLER_REFERENCE_SEGMENTS,
    timestep_s: float = CRAWLER_REFERENCE_TIMESTEP_S,
    runs: int = CRAWLER_REFERENCE_RUNS,
) -> dict:
    """The ensemble mean of the crawler's steady-state strain per cycle (see
    CRAWLER_REFERENCE_SEGMENTS): ``mean``, ``sem`` (its standard error), ``sd`` (one cycle's
    scatter), ``samples``, ``first_cycle_spread`` (the largest relative difference between the
    runs' first cycles: how sensitive one cycle is; None for one run), and the settings."""
    from magbots.locomotion import crawl

    # uncompensated (the reference measured so far; at 3.125e-5 s discrete's own damping is
    # a loss time of ~3e-5 s, 5 % of the elastomer's)
    p = PRESETS["accurate"].with_(segments_per_cell=segments, timestep_s=timestep_s, damping_compensation=0.0)
    samples, firsts = [], []
    for k in range(runs):
        peak = CRAWLER_PEAK_MT * (1.0 + k * CRAWLER_PERTURBATION)
        r = crawl(scene, peak_mT=peak, cycles=CRAWLER_CYCLES, frequency_hz=CRAWLER_FREQUENCY_HZ, preset=p)
        if not r["completed"]:
            raise RuntimeError("; ".join(r["warnings"]) or "the reference run did not complete")
        firsts.append(r["strain_each_cycle"][0])
        samples += r["strain_each_cycle"][1:]
    x = np.asarray(samples)
    mean = float(x.mean())
    sd = float(x.std(ddof=1)) if len(x) > 1 else 0.0
    spread = (max(firsts) - min(firsts)) / abs(mean) if runs > 1 and mean else None
    return {
        "mean": mean,
        "sem": sd / math.sqrt(len(x)),
        "sd": sd,
        "samples": [float(v) for v in x],
        "first_cycle_spread": None if spread is None else float(spread),
        "runs": runs,
        "cycles": CRAWLER_CYCLES,
        "perturbation": CRAWLER_PERTURBATION,
        **_settings(p),
    }


def crawler_rows(presets: list[Preset]) -> tuple[list[dict], str | None, dict | None]:
    """The crawler's steady-state strain per cycle (peak 28 mT, 1 Hz) against the ensemble
    reference (:func:`crawler_reference`); error = |mean / reference - 1|, where a row's mean
    is over its own steady-state cycles (a deterministic setting repeats one value)."""
    try:
        import magbots.locomotion  # noqa: F401
    except ImportError:
        return [], "magbots.locomotion is not available: crawler rows skipped", None
    names = [n for n in scene_names() if n.startswith("crawler")]
    if not names:
        return [], "no crawler scene under envs/: crawler rows skipped", None
    scene = load_scene(names[0])
    try:
        ref = crawler_reference(scene)
        check = crawler_reference(scene, CRAWLER_CHECK_SEGMENTS, CRAWLER_CHECK_TIMESTEP_S, runs=1)
    except Exception as e:
        return [], f"crawler reference failed ({type(e).__name__}: {e}): crawler rows skipped", None
    ref["check"] = check
    ref["check_difference"] = abs(check["mean"] / ref["mean"] - 1.0) if ref["mean"] else None
    rows = []
    for p in presets:
        t0 = time.perf_counter()
        try:
            strains = crawler_steady_strains(scene, p)
        except Exception as e:  # reported in the row, never swallowed
            strains, failure = [], f"{type(e).__name__}: {e}"
        else:
            failure = None
        wall = time.perf_counter() - t0
        mean = float(np.mean(strains)) if strains else None
        rows.append(
            {
                "problem": "crawler",
                "preset": preset_name_of(p, DYNAMIC_KEYS),
                "error": abs(mean / ref["mean"] - 1.0) if mean is not None and ref["mean"] else None,
                "wall_s_per_sim_s": wall / (CRAWLER_CYCLES / CRAWLER_FREQUENCY_HZ),
                "cost_kind": "wall_s_per_sim_s (build included)",
                "scene": scene.name,
                "strain_per_cycle": mean,
                "cycle_sd": float(np.std(strains, ddof=1)) if len(strains) > 1 else None,
                "reference_sem_relative": ref["sem"] / abs(ref["mean"]) if ref["mean"] else None,
                "failure": failure,
                **_settings(p),
            }
        )
    return rows, None, ref


# ----------------------------------------------------------------------------- fronts, presets


def pareto_front(rows: list[dict]) -> list[dict]:
    """Rows not beaten by another on both error and cost (lower is better), by cost."""
    ok = sorted(
        (r for r in rows if r.get("error") is not None), key=lambda r: (r["wall_s_per_sim_s"], r["error"])
    )
    front, best = [], math.inf
    for r in ok:
        if r["error"] < best:
            front.append(r)
            best = r["error"]
    return front


@dataclass
class Candidate:
    preset: Preset
    errors: dict[str, float] = field(default_factory=dict)
    cost: float = math.inf
    static_cost: float = math.inf  # eight-cell static solve wall s at its tolerance

    @property
    def error(self) -> float:
        """The worst error over the static reference problems (the presets' targets)."""
        vals = [v for k, v in self.errors.items() if k in STATIC_PROBLEMS]
        return max(vals) if vals else math.inf


def pick_presets(candidates: list[Candidate]) -> dict[str, Candidate | None]:
    out: dict[str, Candidate | None] = {}
    # dynamics cost first; among settings of one (n, dt, integrator) the cheaper static solve
    by_cost = sorted(
        (c for c in candidates if math.isfinite(c.error)),
        key=lambda c: (float(f"{c.cost:.2g}"), c.static_cost),
    )
    for name in ("accurate", "balanced"):
        out[name] = next((c for c in by_cost if c.error < TARGETS[name]), None)
    limit = out["accurate"].cost / FAST_COST_RATIO if out["accurate"] else math.inf
    out["fast"] = next((c for c in by_cost if c.error < TARGETS["fast"] and c.cost <= limit), None)
    return out


# ----------------------------------------------------------------------------- the sweep


def run_accuracy(quick: bool = False) -> dict:
    """The whole sweep. ``quick`` trims the grids (for a smoke run)."""
    segments = (3, 4, 8) if quick else SEGMENTS
    timesteps = (1e-3, 2.5e-4) if quick else TIMESTEPS
    integrators = ("discrete", "Euler") if quick else INTEGRATORS
    eight_segments = (3,) if quick else EIGHT_CELL_SEGMENTS
    notes: list[str] = []
    cant = load_scene("cantilever")
    base = PRESETS["balanced"]

    PROGRESS("cantilever statics")
    static_presets = [base.with_(segments_per_cell=n) for n in segments]
    static_presets += [PRESETS[k] for k in PRESETS]
    static_presets += [
        base.with_(segments_per_cell=n, static_tolerance=t) for n in (4, 12) for t in (1e-4, 1e-8)
    ]
    rows = cantilever_static_rows(cant, _unique(static_presets))

    PROGRESS("cantilever dynamics reference")
    reference = cantilever_dynamic_reference(cant)
    PROGRESS("cantilever dynamics sweep")
    dyn_presets = [
        base.with_(segments_per_cell=n, timestep_s=dt, integrator=i, damping_compensation=f)
        for n in segments
        for dt in timesteps
        for i in integrators
        for f in (COMPENSATIONS if i == "discrete" else (0.0,))
    ]
    dyn_presets += [PRESETS[k] for k in PRESETS]
    rows += cantilever_dynamic_rows(cant, _unique(dyn_presets), reference)

    eight = load_scene("eight-cell")
    eight_presets = [
        base.with_(segments_per_cell=n, static_shape_tolerance_rad=tol)
        for tol in (EIGHT_CELL_TOLERANCES_RAD[:1] if quick else EIGHT_CELL_TOLERANCES_RAD)
        for n in (eight_segments if tol == EIGHT_CELL_TOLERANCES_RAD[0] else eight_segments[1:])
    ]
    if not quick:
        eight_presets += [base.with_(segments_per_cell=4, solver=s) for s in SOLVERS if s != base.solver]
        eight_presets += [PRESETS[k] for k in PRESETS]
    eight_ref = eight_cell_reference(eight)
    if not quick:
        check = eight_cell_reference(eight, EIGHT_CELL_CHECK_SEGMENTS)
        spread = max(abs(c / r - 1.0) for c, r in zip(check, eight_ref, strict=True))
        notes.append(
            f"eight-cell reference: {EIGHT_CELL_REFERENCE_SEGMENTS} segments per cell; the "
            f"{EIGHT_CELL_CHECK_SEGMENTS}-segment solve differs from it by {100 * spread:.2f} % "
            "(the reference's own uncertainty)"
        )
    rows += eight_cell_rows(eight, _unique(eight_presets), eight_ref)

    PROGRESS("crawler")
    crawl_ref = None
    if quick:
        notes.append("quick run: crawler rows skipped")
    else:
        crawl_presets = [PRESETS[k] for k in PRESETS]
        bal = PRESETS["balanced"]
        crawl_presets += [bal.with_(timestep_s=bal.timestep_s / f) for f in CRAWLER_TIMESTEP_DIVISORS]
        crawl_rows, note, crawl_ref = crawler_rows(crawl_presets)
        rows += crawl_rows
        if note:
            notes.append(note)
        if crawl_ref:
            c = crawl_ref["check"]
            notes.append(
                f"crawler reference: steady-state strain per cycle {100 * crawl_ref['mean']:.2f} % "
                f"of the body length, standard error {100 * crawl_ref['sem']:.3f} % (one cycle's sd "
                f"{100 * crawl_ref['sd']:.3f} %), {len(crawl_ref['samples'])} cycles from "
                f"{crawl_ref['runs']} runs at {crawl_ref['segments_per_cell']} segments per cell, "
                f"dt {crawl_ref['timestep_s']:g} s; the runs' first cycles differ by "
                f"{100 * (crawl_ref['first_cycle_spread'] or 0.0):.2f} % (relative) for a "
                f"{CRAWLER_PERTURBATION:g} relative change of the field; the check at "
                f"{c['segments_per_cell']} segments, dt {c['timestep_s']:g} s gives "
                f"{100 * c['mean']:.2f} %, {100 * crawl_ref['check_difference']:.1f} % from the "
                "reference (its own uncertainty)"
            )

    PROGRESS("preset candidates")
    candidates = _candidates(rows, eight, eight_segments, timesteps, integrators)
    picked = pick_presets(candidates)
    shipped = {}
    for name, p in PRESETS.items():
        cand = _candidate_for(candidates, p)
        if cand is None:  # the shipped preset is not on the grid: measure it
            cand = _measure_candidate(p, rows, eight)
        shipped[name] = cand
    return {
        "rows": rows,
        "preset_rows": preset_rows(rows),
        "fronts": {
            prob: [rows.index(r) for r in pareto_front([x for x in rows if x["problem"] == prob])]
            for prob in _problems(rows)
        },
        "candidates": [_candidate_dict(c) for c in candidates],
        "picked": {k: (_candidate_dict(v) if v else None) for k, v in picked.items()},
        "shipped": {k: _candidate_dict(v) for k, v in shipped.items()},
        "crawler_reference": crawl_ref,
        "notes": notes,
    }


#: The keys of a ``preset_rows`` entry (a script reads each preset's error on each problem).
PRESET_ROW_KEYS = ("problem", "preset", "error", "wall_s_per_sim_s", "cost_kind")


def preset_rows(rows: list[dict]) -> list[dict]:
    """One ``{problem, preset, error, wall_s_per_sim_s, cost_kind}`` per problem and shipped
    preset (the rows whose settings are exactly a shipped preset's), in problem order, then
    fast, balanced, accurate. ``error`` is None where the run diverged or did not converge."""
    out = []
    for problem in _problems(rows):
        for name in PRESETS:
            row = next((r for r in rows if r["problem"] == problem and r["preset"] == name), None)
            if row is not None:
                out.append({k: row.get(k) for k in PRESET_ROW_KEYS})
    return out


def _unique(presets: list[Preset]) -> list[Preset]:
    seen, out = set(), []
    for p in presets:
        key = tuple(_settings(p).items())
        if key not in seen:
            seen.add(key)
            out.append(p)
    return out


def _problems(rows: list[dict]) -> list[str]:
    return list(dict.fromkeys(r["problem"] for r in rows))


STATIC_PROBLEMS = ("cantilever-small", "cantilever-large", "eight-cell")
DYNAMIC_PROBLEMS = ("cantilever-dynamic",)


def _row_error(rows: list[dict], problem: str, match: dict) -> float | None:
    for r in rows:
        if r["problem"] == problem and all(r.get(k) == v for k, v in match.items()):
            return r["error"] if r["error"] is not None else math.inf
    return None


def _candidate_errors(rows: list[dict], p: Preset) -> dict[str, float] | None:
    """Static problems at (n, static tolerances), dynamic ones at (n, dt, integrator)."""
    st = _settings(p)
    out = {}
    for problem in STATIC_PROBLEMS:
        match = {"segments_per_cell": st["segments_per_cell"], "solver": st["solver"]}
        if problem == "eight-cell":
            match["static_shape_tolerance_rad"] = st["static_shape_tolerance_rad"]
        e = _row_error(rows, problem, match)
        if e is None:
            return None
        out[problem] = e
    for problem in DYNAMIC_PROBLEMS:
        e = _row_error(rows, problem, {k: st[k] for k in CANDIDATE_DYNAMIC_KEYS})
        out[problem] = math.inf if e is None else e
    return out


def _candidates(rows, eight, segments, timesteps, integrators) -> list[Candidate]:
    base = PRESETS["balanced"]
    out = []
    eight_rows = [r for r in rows if r["problem"] == "eight-cell" and r["solver"] == base.solver]
    static_settings = sorted({(r["segments_per_cell"], r["static_shape_tolerance_rad"]) for r in eight_rows})
    costs: dict[tuple[int, float, str], float] = {}
    for n in sorted({n for n, _ in static_settings}):
        for dt in timesteps:
            for integ in integrators:
                probe = base.with_(segments_per_cell=n, integrator=integ, timestep_s=dt)
                costs[(n, dt, integ)] = eight_cell_step_cost(eight, probe)
    for n, tol in static_settings:
        for dt in timesteps:
            for integ in integrators:
                p = base.with_(
                    segments_per_cell=n,
                    timestep_s=dt,
                    integrator=integ,
                    static_shape_tolerance_rad=tol,
                    damping_compensation=1.0 if integ == "discrete" else 0.0,
                )
                errs = _candidate_errors(rows, p)
                if errs is None or not math.isfinite(costs[(n, dt, integ)]):
                    continue
                static_cost = next(
                    (
                        r["wall_s_per_sim_s"]
                        for r in eight_rows
                        if r["segments_per_cell"] == n and r["static_shape_tolerance_rad"] == tol
                    ),
                    math.inf,
                )
                out.append(Candidate(p, errs, costs[(n, dt, integ)], static_cost))
    return out


def _candidate_for(candidates: list[Candidate], p: Preset) -> Candidate | None:
    keys = (*CANDIDATE_DYNAMIC_KEYS, "static_shape_tolerance_rad")
    for c in candidates:
        if all(_settings(c.preset)[k] == _settings(p)[k] for k in keys):
            return Candidate(p, c.errors, c.cost, c.static_cost)
    return None


def _measure_candidate(p: Preset, rows: list[dict], eight_scene: Scene) -> Candidate:
    st = _settings(p)
    eight = [r for r in rows if r["problem"] == "eight-cell"]
    loose = ("segments_per_cell", "solver", "static_shape_tolerance_rad")
    same = [r for r in eight if all(r[k] == st[k] for k in STATIC_KEYS)] or [
        r for r in eight if all(r[k] == st[k] for k in loose)
    ]
    static_cost = same[0]["wall_s_per_sim_s"] if same else math.inf
    return Candidate(p, _candidate_errors(rows, p) or {}, eight_cell_step_cost(eight_scene, p), static_cost)


def _candidate_dict(c: Candidate) -> dict:
    errors = {k: (v if math.isfinite(v) else None) for k, v in c.errors.items()}
    return {
        "error": c.error if math.isfinite(c.error) else None,
        "errors": errors,
        "error_kind": "worst over the static problems " + ", ".join(STATIC_PROBLEMS),
        "wall_s_per_sim_s": c.cost,
        "cost_kind": "eight-cell dynamics wall s per simulated s",
        "static_solve_wall_s": c.static_cost if math.isfinite(c.static_cost) else None,
        **_settings(c.preset),
    }


# ----------------------------------------------------------------------------- output


def table(result: dict) -> str:
    cols = [
        ("problem", "problem", "s"),
        ("preset", "preset", "s"),
        ("segments_per_cell", "n", "d"),
        ("timestep_s", "dt_s", ".1e"),
        ("integrator", "integrator", "s"),
        ("solver", "solver", "s"),
        ("static_tolerance", "static_tol", ".0e"),
        ("static_shape_tolerance_rad", "shape_tol", ".0e"),
        ("error", "error", ".2e"),
        ("wall_s_per_sim_s", "cost", ".2e"),
        ("cost_kind", "cost_kind", "s"),
    ]
    parts = [format_table(result["rows"], cols)]
    pcols = [
        ("name", "preset", "s"),
        ("segments_per_cell", "n", "d"),
        ("timestep_s", "dt_s", ".1e"),
        ("integrator", "integrator", "s"),
        ("static_shape_tolerance_rad", "shape_tol", ".0e"),
        ("error", "worst static error", ".2e"),
        ("e_large", "cantilever-large", ".2e"),
        ("e_dyn", "cantilever-dynamic", ".2e"),
        ("e_eight", "eight-cell", ".2e"),
        ("wall_s_per_sim_s", "wall s / sim s (eight-cell)", ".3e"),
        ("static_solve_wall_s", "eight-cell static solve s", ".2f"),
    ]
    for title, key in (("Shipped presets", "shipped"), ("Picked from the front", "picked")):
        prow = []
        for name, c in result[key].items():
            if c is None:
                prow.append({"name": name + " (none meets the target)"})
                continue
            e = c["errors"]
            prow.append(
                {
                    "name": name,
                    **c,
                    "e_large": e.get("cantilever-large"),
                    "e_dyn": e.get("cantilever-dynamic"),
                    "e_eight": e.get("eight-cell"),
                }
            )
        parts.append(
            f"\n{title} (error = worst over the static problems; cost = eight-cell dynamics):\n"
            + format_table(prow, pcols)
        )
    crawl = [r for r in result["rows"] if r["problem"] == "crawler"]
    if crawl:
        ccols = [
            ("preset", "preset", "s"),
            ("segments_per_cell", "n", "d"),
            ("timestep_s", "dt_s", ".2e"),
            ("strain_per_cycle", "strain/cycle", ".4f"),
            ("cycle_sd", "cycle sd", ".4f"),
            ("error", "error vs reference", ".3f"),
            ("reference_sem_relative", "reference sem (rel)", ".3f"),
            ("wall_s_per_sim_s", "wall s / sim s", ".3f"),
        ]
        parts.append("\nCrawler, steady-state strain per cycle (28 mT, 1 Hz):\n" + format_table(crawl, ccols))
    parts.extend(f"note: {n}" for n in result["notes"])
    return "\n".join(parts)


def plot(result: dict, path) -> None:
    """Error against cost, log-log, one panel per problem, Pareto front drawn; atomic."""
    from magbots.bench import figure

    rows = result["rows"]
    problems = _problems(rows)
    n_panels = len(problems) + 1
    with figure(path, n_panels, size=(4.6, 3.9), n_cols=min(3, n_panels)) as axes:
        _plot_panels(result, rows, problems, axes)


def _plot_panels(result: dict, rows: list[dict], problems: list[str], axes: list) -> None:
    for ax, prob in zip(axes, problems, strict=False):
        pts = [r for r in rows if r["problem"] == prob and r["error"] is not None and r["error"] > 0]
        ax.loglog(
            [r["wall_s_per_sim_s"] for r in pts],
            [r["error"] for r in pts],
            "o",
            ms=3,
            color="0.6",
            label="settings",
        )
        front = [r for r in pareto_front(pts)]
        ax.loglog(
            [r["wall_s_per_sim_s"] for r in front],
            [r["error"] for r in front],
            "-o",
            ms=4,
            color="C0",
            label="Pareto front",
        )
        for r in pts:
            if r.get("preset"):
                ax.annotate(r["preset"], (r["wall_s_per_sim_s"], r["error"]), fontsize=8, color="C3")
        kind = pts[0]["cost_kind"] if pts else ""
        ax.set_title(prob, fontsize=10)
        ax.set_xlabel("static solve wall (s)" if kind == "static_solve_wall_s" else "wall s / simulated s")
        ax.set_ylabel("relative error")
        ax.grid(True, which="both", alpha=0.3)
    ax = axes[-1]
    cands = [c for c in result["candidates"] if c["error"]]
    ax.loglog([c["wall_s_per_sim_s"] for c in cands], [c["error"] for c in cands], "o", ms=3, color="0.6")
    front = pareto_front([{**c} for c in cands])
    ax.loglog([c["wall_s_per_sim_s"] for c in front], [c["error"] for c in front], "-o", ms=4, color="C0")
    for name, c in result["shipped"].items():
        if c and c["error"]:
            ax.loglog([c["wall_s_per_sim_s"]], [c["error"]], "s", color="C3")
            ax.annotate(name, (c["wall_s_per_sim_s"], c["error"]), fontsize=8, color="C3")
    for target in TARGETS.values():
        ax.axhline(target, ls=":", lw=0.8, color="C3")
    ax.set_title("presets: worst error vs eight-cell cost", fontsize=10)
    ax.set_xlabel("wall s / simulated s")
    ax.set_ylabel("worst relative error")
    ax.grid(True, which="both", alpha=0.3)
