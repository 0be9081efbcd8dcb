"""Calibrate the fitted joint model on the eight-cell reference (SPEC.md 2.2).

The paper gives five numbers: at +10 mT a zigzag storing 0.35 mJ; at -10 mT a sinusoid of
1/3 the zigzag's amplitude storing 0.08 mJ; at -150 mT the zigzag's amplitude again,
storing 9.0 mJ. Each joint parameter is fitted to the quantity it governs:
- the A joint's fold stiffness (film side) to the +10 mT folding energy (brentq);
- the block stiffness beyond the free range is derived (EI_cell / T_cell), because the
  bending references are insensitive to it: a first two-parameter Nelder-Mead fit of both
  moved E(-150 mT) by 3 % while the block stiffness went from 2e-3 to 2.5e-2 N m/rad
  (README "Calibration"). The bending branch is governed by the cells' own E I (from the
  measured G_c), which we keep.
The other four numbers are then predictions, reported with their residuals. Everything else
(cell stiffness, magnetization, densities, friction) stays at its measured or documented
value.

Run ``python -m magbots.calibration [--preset P] [--json]``; it prints the fit, the
residuals, and the values to write into ``assets/joints-fitted.toml`` (the "fitted" joint
model; the default, assets/joints.toml, is derived from the FE reference instead, issue 9).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np
from scipy.optimize import brentq

from magbots import measure
from magbots.physics import build
from magbots.scene import Scene, load_scene
from magbots.statics import StaticSolver

REFERENCE = {
    "energy_plus10_mJ": 0.35,
    "energy_minus10_mJ": 0.08,
    "amplitude_ratio_minus10": 1.0 / 3.0,
    "amplitude_ratio_minus150": 1.0,
    "energy_minus150_mJ": 9.0,
}


def fitted_eight_cell() -> Scene:
    """The eight-cell scene with the fitted joint model (assets/joints-fitted.toml), the model
    this calibration fits and docs/calibration.json records. (Its A joints resolve the same in
    either joint model but for the fold stiffness, which the fit replaces.)"""
    from magbots.api import with_joint_model

    return with_joint_model(load_scene("eight-cell"), "fitted")


def with_fold_stiffness(scene: Scene, fold: float) -> Scene:
    joints = tuple(
        dataclasses.replace(j, fold_stiffness_Nm_per_rad=fold) for j in scene.structure.joints
    )
    return dataclasses.replace(scene, structure=dataclasses.replace(scene.structure, joints=joints))


def eight_cell_metrics(scene: Scene, preset: str = "balanced") -> dict[str, float]:
    built = build(scene, preset)
    out: dict[str, float] = {}
    amps, energy = {}, {}
    for field_mT in (10.0, -10.0, -150.0):
        solver = StaticSolver(built)
        result = solver.solve(np.array([0.0, 0.0, field_mT * 1e-3]))
        amps[field_mT] = measure.amplitude_m(measure.centerline(built, solver.data))
        e = measure.energies(built, solver.data)
        energy[field_mT] = e
        out[f"converged_{field_mT:+.0f}"] = float(result.converged)
    out.update(
        energy_plus10_mJ=energy[10.0].strain_J * 1e3,
        energy_minus10_mJ=energy[-10.0].strain_J * 1e3,
        amplitude_ratio_minus10=amps[-10.0] / amps[10.0],
        amplitude_ratio_minus150=amps[-150.0] / amps[10.0],
        energy_minus150_mJ=energy[-150.0].strain_J * 1e3,
        amplitude_plus10_mm=amps[10.0] * 1e3,
        amplitude_minus10_mm=amps[-10.0] * 1e3,
        amplitude_minus150_mm=amps[-150.0] * 1e3,
        film_share_plus10=energy[10.0].film_J / energy[10.0].strain_J,
        cells_share_minus10=energy[-10.0].cells_J / energy[-10.0].strain_J,
    )
    return out


def objective(metrics: dict[str, float]) -> float:
    """Sum of squared log-ratios to the paper over all five references (reported)."""
    return sum(math.log(max(metrics[k], 1e-12) / v) ** 2 for k, v in REFERENCE.items())


def folding_energy_mJ(scene: Scene, fold: float, preset: str) -> tuple[float, bool]:
    built = build(with_fold_stiffness(scene, fold), preset)
    solver = StaticSolver(built)
    result = solver.solve(np.array([0.0, 0.0, 10e-3]))
    return measure.energies(built, solver.data).strain_J * 1e3, result.converged


def fit(preset: str = "balanced", bracket: tuple[float, float] = (1e-4, 5e-4)) -> dict:
    """Fit the fold stiffness so that +10 mT stores the paper's 0.35 mJ (one equation, one
    unknown: brentq on log k), then report all five references at the fitted value.

    The folding energy is not monotonic in k: a soft hinge folds far but stores little per
    radian, a stiff one barely folds; it peaks near 1e-4 N m/rad at about 0.39 mJ, so 0.35 mJ
    has two roots. The bracket takes the stiffer one, whose folds stay near 1 rad as SPEC.md
    section 2 estimates (the softer root stands the cells almost upright and does not settle
    on the substrate)."""
    base = fitted_eight_cell()
    target = REFERENCE["energy_plus10_mJ"]
    history = []

    def g(log_k: float) -> float:
        energy, converged = folding_energy_mJ(base, 10.0**log_k, preset)
        history.append(
            {
                "fold_stiffness_Nm_per_rad": 10.0**log_k,
                "energy_plus10_mJ": energy,
                "converged": converged,
            }
        )
        print(
            f"fold {10.0**log_k:.4e} N m/rad -> {energy:.4f} mJ (converged {converged})", flush=True
        )
        return math.log(energy / target)

    log_k = brentq(g, *np.log10(bracket), xtol=2e-3)
    fold = 10.0**log_k
    metrics = eight_cell_metrics(with_fold_stiffness(base, fold), preset)
    residuals = {k: metrics[k] / v - 1.0 for k, v in REFERENCE.items()}
    return {
        "fold_stiffness_Nm_per_rad": fold,
        "fitted_to": "energy_plus10_mJ",
        "objective_all_five": objective(metrics),
        "metrics": metrics,
        "reference": REFERENCE,
        "relative_residuals": residuals,
        "history": history,
        "preset": preset,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="balanced")
    p.add_argument("--json", action="store_true")
    p.add_argument(
        "--write", metavar="F.json", help="also write the record (docs/calibration.json)"
    )
    args = p.parse_args()
    out = fit(args.preset)
    if args.write:
        from magbots.io import atomic_write_json

        atomic_write_json(args.write, out)
    print(json.dumps(out, indent=2) if args.json else out)


if __name__ == "__main__":
    main()
