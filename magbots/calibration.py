"""Fit the joint model's two free parameters on the eight-cell reference (SPEC.md 2.2).

Fitted: the asymmetric joint's fold stiffness (film side) and block stiffness (beyond
the free range). Targets, from the paper: at +10 mT a zigzag storing 0.35 mJ; at -10 mT a
sinusoid of 1/3 the zigzag's amplitude storing 0.08 mJ; at -150 mT the zigzag's amplitude
again, storing 9.0 mJ. The objective is the sum of squared log-ratios of the five
quantities (each counts as a factor, not an absolute difference). Everything else (cell
bending stiffness from G_c, magnetization, densities, friction) stays at its measured or
documented value.

Run ``python -m magbots.calibration [--preset P] [--json]``; it prints the fit, the
residuals, and the values to write into ``assets/joints.toml``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np
from scipy.optimize import minimize

from magbots.build import build
from magbots.scene import Scene, load_scene
from magbots.statics import StaticSolver
from magbots import measure

REFERENCE = {
    "energy_plus10_mJ": 0.35,
    "energy_minus10_mJ": 0.08,
    "amplitude_ratio_minus10": 1.0 / 3.0,
    "amplitude_ratio_minus150": 1.0,
    "energy_minus150_mJ": 9.0,
}


def with_joint_stiffness(scene: Scene, fold: float, block: float) -> Scene:
    joints = tuple(dataclasses.replace(j, fold_stiffness_Nm_per_rad=fold, block_stiffness_Nm_per_rad=block)
                   for j in scene.structure.joints)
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
    return sum(math.log(max(metrics[k], 1e-12) / v) ** 2 for k, v in REFERENCE.items())


def fit(preset: str = "balanced", x0: tuple[float, float] = (1e-4, 2e-3)) -> dict:
    base = load_scene("eight-cell")
    history = []

    def f(logk: np.ndarray) -> float:
        fold, block = 10.0 ** logk
        metrics = eight_cell_metrics(with_joint_stiffness(base, fold, block), preset)
        value = objective(metrics)
        history.append((fold, block, value))
        print(f"fold {fold:.3e} block {block:.3e} objective {value:.4f}", flush=True)
        return value

    res = minimize(f, np.log10(x0), method="Nelder-Mead",
                   options={"xatol": 0.02, "fatol": 1e-3, "maxfev": 40})
    fold, block = 10.0 ** res.x
    metrics = eight_cell_metrics(with_joint_stiffness(base, fold, block), preset)
    residuals = {k: metrics[k] / v - 1.0 for k, v in REFERENCE.items()}
    return {"fold_stiffness_Nm_per_rad": fold, "block_stiffness_Nm_per_rad": block,
            "objective": objective(metrics), "metrics": metrics, "reference": REFERENCE,
            "relative_residuals": residuals, "evaluations": len(history), "preset": preset}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="balanced")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    out = fit(args.preset)
    print(json.dumps(out, indent=2) if args.json else out)


if __name__ == "__main__":
    main()
