"""Convergence studies of the FE reference: ``python -m magbots.reference.studies [--quick]``.

Prints, as JSON, for a few scenes and fields: the amplitude and strain energies
* on the default mesh and one refined by r = 2 (element sizes / 2, 2x the elements per direction);
* with the largest field increment 2.5 mT (default) and 0.5 mT (load-step convergence);
* with the contact penalty factor 100 (default) and 1000 (its effect on the answer).
docs/fidelity.md quotes the output.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from magbots.reference.contact import PENALTY
from magbots.reference.mesh import MeshParams
from magbots.reference.model import ReferenceModel, reference_point
from magbots.scene import load_scene

CASES = (("two-cell-a", 10.0), ("two-cell-a", -10.0), ("two-cell-s", -10.0), ("four-cell-sas", 10.0))


def _point(
    name: str, field_mT: float, refine: float = 1.0, step_T: float = 2.5e-3, penalty: float = PENALTY
) -> dict:
    scene = load_scene(name)
    model = ReferenceModel.from_scene(scene, mesh=MeshParams().refined(refine), penalty=penalty)
    t0 = time.perf_counter()
    p = reference_point(model, model.solve((0.0, field_mT * 1e-3), max_step_T=step_T), name, t0)
    return {
        "scene": name,
        "field_mT": field_mT,
        "refine": refine,
        "max_step_mT": step_T * 1e3,
        "penalty": penalty,
        "dofs": p["mesh"]["dofs"],
        "amplitude_mm": p["amplitude_mm"],
        "strain_energy_mJ": p["strain_energy_mJ"],
        "turning_deg": p["joint_turning_deg"],
        "converged": p["converged"],
        "wall_s": p["wall_s"],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m magbots.reference.studies")
    ap.add_argument("--quick", action="store_true", help="the two-cell A joint only")
    args = ap.parse_args(argv)
    cases = CASES[:2] if args.quick else CASES
    out = []
    for name, b in cases:
        for kw in ({}, {"refine": 2.0}, {"step_T": 0.5e-3}, {"penalty": 10 * PENALTY}):
            out.append(_point(name, b, **kw))
            print(json.dumps(out[-1]), file=sys.stderr, flush=True)
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
