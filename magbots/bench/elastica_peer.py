"""A peer: PyElastica (Cosserat rods) on the same magnetic cantilever, against magbots.

The cantilever: one magnetic cell (L = 15 mm, W x T = 7 x 2 mm, the builder's bilayer EI),
clamped at the left end, magnetized along its length, in a 50 mT field along +z (tip angle
1.33 rad, well past small deflection). Reference: the exact elastica
(``theory.cantilever_large_deflection``). Tip error = the larger relative error of the tip
angle and the tip deflection.

PyElastica side (written here, not shipped by PyElastica): a ``MagneticTorque`` forcing puts
the torque M (A_cross dl) (t x B) on every element, m along the element's current tangent
t, turned into the material frame as PyElastica's external torques are. The rod's circular
cross-section has the cell's area (so the same mass per length) and a Young's modulus that
gives the same EI; shear modulus E / 3 (incompressible). It is settled by dynamic relaxation
(PositionVerlet with PyElastica's analytical linear damper, the damping rate tuned for the
fastest settling), at the largest timestep its stability allows (found by halving), with
the fewest elements whose settled tip error is under the target (1 %). The solve stops at
the first check (every CHECK_S of simulated time) where the tip error is under the target
and the tip angle moved less than STILL_RAD = 1e-5 rad since the last check.

magbots side: the cheapest segments per cell whose converged static tip error is under the
target; the solve is ``StaticSolver.solve`` (discrete-integrator relaxation to its own,
stricter convergence criterion). "End to end" includes building the model (scene -> MjSpec
-> MjModel, and the StaticSolver) for magbots, and building and finalizing the simulator for
PyElastica. Numba compilation is excluded by a warm-up run (its one-time cost is reported).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from magbots import theory
from magbots.bench import format_table
from magbots.bench.accuracy import cantilever_beam, tip
from magbots.physics import build
from magbots.presets import PRESETS
from magbots.scene import load_scene
from magbots.statics import StaticSolver

FIELD_T = 0.05
TARGET = 1e-2
CHECK_S = 2e-3
MAX_TIME_S = 0.5
ELEMENT_COUNTS = (20, 40, 60, 80, 120, 160)
DAMPING_RATES = (150.0, 300.0, 600.0)
REPEATS = 3
STILL_RAD = 1e-5


def _exact(scene):
    length, ei, c = cantilever_beam(scene)
    return theory.cantilever_large_deflection(c * FIELD_T, length, ei)


def _tip_error(angle: float, z: float, exact) -> float:
    return max(abs(angle / exact.tip_angle_rad - 1.0), abs(z / exact.tip_z - 1.0))


# ----------------------------------------------------------------------------- magbots


def magbots_side(scene, exact) -> dict:
    base = PRESETS["balanced"]
    field = np.array([0.0, 0.0, FIELD_T])
    for n in range(3, 33):
        preset = base.with_(segments_per_cell=n)
        built = build(scene, preset)
        solver = StaticSolver(built)
        r = solver.solve(field)
        angle, point = tip(built, solver.data)
        err = _tip_error(angle, point[2], exact)
        if r.converged and err < TARGET:
            break
    solve_s, e2e_s = math.inf, math.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        built = build(scene, preset)
        solver = StaticSolver(built)
        t1 = time.perf_counter()
        r = solver.solve(field)
        t2 = time.perf_counter()
        solve_s, e2e_s = min(solve_s, t2 - t1), min(e2e_s, t2 - t0)
    angle, point = tip(built, solver.data)
    return {
        "segments_per_cell": n,
        "tip_error": _tip_error(angle, point[2], exact),
        "solve_s": solve_s,
        "end_to_end_s": e2e_s,
        "relaxation_steps": r.steps,
        "converged": r.converged,
    }


# ----------------------------------------------------------------------------- PyElastica


def _make_forcing_class(ea):
    class MagneticTorque(ea.NoForces):
        """Torque density M x B on every element, m along the element's current tangent."""

        def __init__(self, magnetization_A_per_m: float, area_m2: float, field_T: np.ndarray):
            super().__init__()
            self.m_per_length = magnetization_A_per_m * area_m2
            self.field = np.asarray(field_T, dtype=float)

        def apply_torques(self, system, time: float = 0.0) -> None:
            m_lab = system.tangents * (self.m_per_length * system.rest_lengths)  # (3, n)
            tau_lab = np.cross(m_lab.T, self.field).T
            system.external_torques += np.einsum("ijk,jk->ik", system.director_collection, tau_lab)

    return MagneticTorque


def _elastica_build(ea, scene, n_elements: int, dt: float, damping: float):
    cell = scene.structure.cells[0]
    length, ei, _ = cantilever_beam(scene)
    area = cell.width_m * cell.thickness_m
    radius = math.sqrt(area / math.pi)
    inertia = math.pi * radius**4 / 4.0
    youngs = ei / inertia
    from magbots.materials import get_material

    density = get_material(cell.material).density_kg_per_m3

    class Sim(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
        pass

    sim = Sim()
    rod = ea.CosseratRod.straight_rod(
        n_elements,
        np.zeros(3),
        np.array([1.0, 0.0, 0.0]),
        np.array([0.0, 0.0, 1.0]),
        length,
        radius,
        density,
        youngs_modulus=youngs,
        shear_modulus=youngs / 3.0,
    )
    sim.append(rod)
    sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,))
    sim.add_forcing_to(rod).using(
        _make_forcing_class(ea),
        magnetization_A_per_m=cell.magnetization_A_per_m,
        area_m2=area,
        field_T=np.array([0.0, 0.0, FIELD_T]),
    )
    sim.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=damping, time_step=dt)
    sim.finalize()
    stepper = ea.PositionVerlet()
    return sim, rod, stepper


def _elastica_tip(rod) -> tuple[float, float]:
    t = rod.tangents[:, -1]
    return math.atan2(t[2], t[0]), float(rod.position_collection[2, -1])


def _elastica_solve(
    ea, sim, rod, stepper, dt: float, exact, target: float
) -> tuple[bool, float, float, float]:
    """Relax until under target and still; (ok, simulated s, tip error, solve wall s)."""
    dt = np.float64(dt)
    per_check = max(1, round(CHECK_S / dt))
    t, prev = np.float64(0.0), math.inf
    t0 = time.perf_counter()
    while t < MAX_TIME_S:
        for _ in range(per_check):
            t = stepper.step(sim, t, dt)
        angle, z = _elastica_tip(rod)
        if not (math.isfinite(angle) and math.isfinite(z)):
            return False, t, math.inf, time.perf_counter() - t0
        err = _tip_error(angle, z, exact)
        if err < target and abs(angle - prev) < STILL_RAD:
            return True, t, err, time.perf_counter() - t0
        prev = angle
    return False, t, _tip_error(*_elastica_tip(rod), exact), time.perf_counter() - t0


def _stable_dt(ea, scene, n: int, exact, damping: float) -> float | None:
    """The largest dt at which the rod relaxes without blowing up: halving from the axial
    wave's crossing time of one element, dl / sqrt(E / rho)."""
    cell = scene.structure.cells[0]
    length, ei, _ = cantilever_beam(scene)
    area = cell.width_m * cell.thickness_m
    youngs = ei / (area**2 / (4.0 * math.pi))
    from magbots.materials import get_material

    dt = length / n / math.sqrt(youngs / get_material(cell.material).density_kg_per_m3)
    while dt > 1e-7:
        sim, rod, stepper = _elastica_build(ea, scene, n, dt, damping)
        ok, _, err, _ = _elastica_solve(ea, sim, rod, stepper, dt, exact, target=1.0)
        if ok and math.isfinite(err):
            return float(dt)
        dt /= 2.0
    return None


def elastica_side(scene, exact, quick: bool, progress: Callable[[str], None]) -> dict:
    import elastica as ea

    t_jit = time.perf_counter()
    sim, rod, stepper = _elastica_build(ea, scene, 10, 1e-5, 300.0)
    _elastica_solve(ea, sim, rod, stepper, 1e-5, exact, target=1.0)
    jit_s = time.perf_counter() - t_jit
    tried = []
    chosen = None
    for n in ELEMENT_COUNTS:
        progress(f"PyElastica {n} elements")
        dt = _stable_dt(ea, scene, n, exact, DAMPING_RATES[1])
        if dt is None:
            tried.append({"n_elements": n, "stable_dt_s": None})
            continue
        best = None
        for damping in DAMPING_RATES[1:2] if quick else DAMPING_RATES:
            sim, rod, stepper = _elastica_build(ea, scene, n, dt, damping)
            ok, sim_t, err, wall = _elastica_solve(ea, sim, rod, stepper, dt, exact, TARGET)
            rec = {
                "n_elements": n,
                "stable_dt_s": dt,
                "damping_per_s": damping,
                "reached": ok,
                "tip_error": err,
                "simulated_s": sim_t,
                "solve_s": wall,
            }
            tried.append(rec)
            if ok and (best is None or wall < best["solve_s"]):
                best = rec
        if best is not None:
            chosen = best
            break
    if chosen is None:
        return {"available": True, "reached": False, "tried": tried, "numba_warmup_s": jit_s}
    n, dt, damping = chosen["n_elements"], chosen["stable_dt_s"], chosen["damping_per_s"]
    solve_s, e2e_s, err = math.inf, math.inf, chosen["tip_error"]
    for _ in range(1 if quick else REPEATS):
        t0 = time.perf_counter()
        sim, rod, stepper = _elastica_build(ea, scene, n, dt, damping)
        ok, sim_t, err, wall = _elastica_solve(ea, sim, rod, stepper, dt, exact, TARGET)
        e2e_s = min(e2e_s, time.perf_counter() - t0)
        solve_s = min(solve_s, wall)
    return {
        "available": True,
        "reached": True,
        "n_elements": n,
        "timestep_s": dt,
        "damping_per_s": damping,
        "tip_error": err,
        "simulated_s": sim_t,
        "steps": round(sim_t / dt),
        "solve_s": solve_s,
        "end_to_end_s": e2e_s,
        "numba_warmup_s": jit_s,
        "tried": tried,
    }


def run_peer(quick: bool = False, progress: Callable[[str], None] = lambda _m: None) -> dict:
    scene = load_scene("cantilever")
    exact = _exact(scene)
    progress("magbots side")
    ours = magbots_side(scene, exact)
    result = {
        "field_T": FIELD_T,
        "target_tip_error": TARGET,
        "exact_tip_angle_rad": exact.tip_angle_rad,
        "magbots": ours,
        "notes": [],
    }
    try:
        import elastica  # noqa: F401
    except ImportError as e:
        result["pyelastica"] = {"available": False}
        result["notes"].append(f"PyElastica is not installed ({e}); `pip install pyelastica` to run the peer")
        return result
    peer = elastica_side(scene, exact, quick, progress)
    result["pyelastica"] = peer
    if peer.get("reached"):
        result["ratio_solve"] = peer["solve_s"] / ours["solve_s"]
        result["ratio_end_to_end"] = peer["end_to_end_s"] / ours["end_to_end_s"]
    else:
        result["notes"].append("PyElastica did not reach the target tip error with the element counts tried")
    return result


def table(result: dict) -> str:
    rows = [
        {"code": "magbots", **result["magbots"], "res": f"{result['magbots']['segments_per_cell']} segments"}
    ]
    pe = result.get("pyelastica", {})
    if pe.get("reached"):
        rows.append(
            {"code": "PyElastica", **pe, "res": f"{pe['n_elements']} elements, dt {pe['timestep_s']:.2e} s"}
        )
    t = format_table(
        rows,
        [
            ("code", "code", "s"),
            ("res", "resolution", "s"),
            ("tip_error", "tip error", ".2e"),
            ("solve_s", "solve s", ".3e"),
            ("end_to_end_s", "end to end s", ".3e"),
        ],
    )
    lines = [
        f"cantilever at {result['field_T'] * 1e3:g} mT "
        f"(exact tip angle {result['exact_tip_angle_rad']:.4f} rad), "
        f"target tip error {result['target_tip_error']:.0%}",
        t,
    ]
    if "ratio_solve" in result:
        lines.append(
            f"PyElastica / magbots: solve {result['ratio_solve']:.0f}x, end to end "
            f"{result['ratio_end_to_end']:.0f}x (numba warm-up {pe['numba_warmup_s']:.1f} s excluded)"
        )
    lines.extend(f"note: {n}" for n in result["notes"])
    return "\n".join(lines)
