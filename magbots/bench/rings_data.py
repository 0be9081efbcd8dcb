"""docs/rings.json, the data behind docs/metamaterials.md's ring tables: per ring scene and
joint model, a balanced sweep -40..+40 mT in 5 mT steps up and back (33 points), and the
effective stiffness along x at strain 0.0025 every 10 mT (each from its own cold solve, as
``magbots stiffness`` does).

    python -m magbots.bench.rings_data [--scenes S,S] [--joints fe,fitted] [-o docs/rings.json]
        [--plots docs]

``--plots DIR`` also writes DIR/SCENE.png for each scene's own joint model (the sweep's
area ratio, strain energy and, on the way up, the stiffness, with five shapes).

The file maps a scene to its record (``sweep_wall_s``, ``stiffness`` {field: [kPa,
converged]}, ``points``) for the scene's own joint model, and "SCENE@MODEL" to the record
for each other model asked for.
"""

from __future__ import annotations

import argparse
import json
import time

from magbots import api
from magbots.io import atomic_write_text
from magbots.physics import build
from magbots.scene import load_scene
from magbots.stiffness import DEFAULT_STRAIN, stiffness_report

POINT_KEYS = ("field_mT", "direction", "mode", "area_ratio", "strain_energy_mJ",
              "magnetic_energy_mJ", "interaction_energy_mJ", "snapped", "energy_released_mJ",
              "static_method", "converged", "wall_s", "contacts", "closure_gap_mm")
STIFFNESS_FIELDS_MT = (-40, -30, -20, -10, 0, 10, 20, 30, 40)


def record(scene: str, joints: str) -> tuple[dict, list[dict]]:
    """(the scene's rings.json record, the sweep's full points with the stiffness on the
    way up, for the plot)."""
    start = time.perf_counter()
    sweep = api.sweep(scene, -40.0, 40.0, 16, preset="balanced", both_ways=True, joints=joints)
    wall = time.perf_counter() - start
    full = [p.to_dict() for p in sweep.points]
    points = [{k: p.get(k) for k in POINT_KEYS} for p in full]
    built = build(api.with_joint_model(scene, joints), "balanced")
    stiffness = {}
    for b in STIFFNESS_FIELDS_MT:
        r = stiffness_report(built, float(b), "x", DEFAULT_STRAIN)
        stiffness[str(b)] = [r["effective_stiffness_kPa"], bool(r["converged"])]
    for p in full:
        if p["direction"] in ("start", "up") and str(round(p["field_mT"])) in stiffness:
            p["effective_stiffness_kPa"] = stiffness[str(round(p["field_mT"]))][0]
    return {"sweep_wall_s": wall, "stiffness": stiffness, "points": points}, full


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m magbots.bench.rings_data")
    parser.add_argument("--scenes", default="ring-outside,ring-inside")
    parser.add_argument("--joints", default="fe,fitted")
    parser.add_argument("-o", "--output", default="docs/rings.json")
    parser.add_argument("--plots", metavar="DIR", default=None)
    args = parser.parse_args(argv)
    out: dict = {}
    for scene in args.scenes.split(","):
        own = load_scene(scene).structure.joint_model
        for joints in args.joints.split(","):
            key = scene if joints == own else f"{scene}@{joints}"
            out[key], full = record(scene, joints)
            print(key, f"{out[key]['sweep_wall_s']:.1f} s", flush=True)
            if args.plots and joints == own:
                from magbots.plots_2d import write_sweep_plot

                write_sweep_plot(f"{args.plots}/{scene}.png", full,
                                 f"{scene} ({joints} joints), balanced",
                                 load_scene(scene).structure.n_rings)
    atomic_write_text(args.output, json.dumps(out, indent=1) + "\n")  # whole or not at all
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
