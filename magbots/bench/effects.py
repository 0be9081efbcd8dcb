"""What each effect costs: one scene built with the magnetic torque alone (the baseline), and
with each other effect switched on alone (plus what it requires, e.g. buoyancy needs
gravity), all at one preset, stepped under the same field in one run.

Variants are made with ``dataclasses.replace`` on the loaded scene, so the structure, arena
and field are the scene's own. Substrate contact starts the chain resting on the floor (the
builder does that), so its cost includes live contacts. Cost = wall time per physics step,
best of a few alternating repeats; ``ratio`` = variant / baseline. The magnetic
interaction (2D scenes only) is refreshed from Python before every step, and its cost is in
the row.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco
import numpy as np

from magbots.bench import format_table
from magbots.physics import build
from magbots.scene import KNOWN_EFFECTS, Scene

FIELD_T = 0.01
REQUIRES = {"buoyancy": ("gravity",)}
#: effects only 2D structures (rings, lattices) take, and those both kinds take
PLANAR_EFFECTS = ("magnetic-interaction",)
BOTH_EFFECTS = ("cell-contact",)
#: Pairs worth showing beside the single effects: contact only matters once gravity presses
#: the chain onto the floor (without gravity the chain lifts off and has few contacts).
EXTRA = (
    ("substrate + gravity", ("substrate", "gravity")),
    ("fluid + buoyancy + gravity", ("fluid", "buoyancy", "gravity")),
)


def _variants(scene: Scene) -> list[tuple[str, frozenset[str]]]:
    out = [("magnetic-torque only", frozenset({"magnetic-torque"}))]
    planar = scene.structure.closed
    for effect in KNOWN_EFFECTS:
        if effect == "magnetic-torque":
            continue
        if effect not in BOTH_EFFECTS and planar != (effect in PLANAR_EFFECTS):
            continue  # each kind of structure gets the effects it can have
        names = {"magnetic-torque", effect, *REQUIRES.get(effect, ())}
        label = effect + "".join(f" (+{r}, required)" for r in REQUIRES.get(effect, ()))
        out.append((label, frozenset(names)))
    for label, extra in EXTRA if not planar else ():
        if all(e in KNOWN_EFFECTS for e in extra):
            out.append((label, frozenset({"magnetic-torque", *extra})))
    out.append((f"the scene's own ({', '.join(sorted(scene.effects))})", scene.effects))
    return out


def run_effects(
    scene: Scene,
    quick: bool = False,
    preset: str | None = None,
    progress: Callable[[str], None] = lambda _m: None,
) -> dict:
    steps = 300 if quick else 2000
    preset = preset or scene.preset
    notes, cases = [], []
    for label, names in _variants(scene):
        try:
            variant = dataclasses.replace(scene, effects=names)
            if "substrate" in names and variant.arena.support == "clamped":
                raise ValueError("a clamped structure has no substrate")
            built = build(variant, preset)
        except Exception as e:
            notes.append(f"{label}: not built on {scene.name} ({type(e).__name__}: {e})")
            continue
        m = built.model
        d = mujoco.MjData(m)
        field = np.zeros(3)
        field[{"x": 0, "y": 1, "z": 2}[scene.field.drive_axis]] = FIELD_T
        built.set_field(d, field)
        mujoco.mj_step(m, d, nstep=20)
        cases.append(
            {
                "label": label,
                "effects": sorted(names),
                "m": m,
                "d": d,
                "ngeom": int(m.ngeom),
                "nv": int(m.nv),
                "best": float("inf"),
                "interaction": built.interaction,
            }
        )
    for _ in range(3):  # alternate the variants so that load from other jobs hits all alike
        for c in cases:
            progress(f"{c['label']}")
            import time

            t0 = time.perf_counter()
            if c["interaction"] is None:
                mujoco.mj_step(c["m"], c["d"], nstep=steps)
            else:  # the cell-to-cell wrenches are refreshed from Python before every step
                for _ in range(steps):
                    c["interaction"].apply(c["m"], c["d"])
                    mujoco.mj_step(c["m"], c["d"])
            c["best"] = min(c["best"], (time.perf_counter() - t0) / steps)
    rows = []
    base = cases[0]["best"] if cases else float("nan")
    for c in cases:
        d = c["d"]
        rows.append(
            {
                "variant": c["label"],
                "effects": c["effects"],
                "nv": c["nv"],
                "ngeom": c["ngeom"],
                "us_per_step": c["best"] * 1e6,
                "steps_per_s": 1.0 / c["best"],
                "ratio": c["best"] / base,
                "contacts": int(d.ncon),
                "finite": bool(np.isfinite(d.qpos).all()),
            }
        )
    return {"scene": scene.name, "preset": preset, "steps": steps, "rows": rows, "notes": notes}


def table(result: dict) -> str:
    t = format_table(
        result["rows"],
        [
            ("variant", "variant", "s"),
            ("nv", "nv", "d"),
            ("ngeom", "ngeom", "d"),
            ("contacts", "contacts", "d"),
            ("us_per_step", "us/step", ".1f"),
            ("steps_per_s", "steps/s", ".0f"),
            ("ratio", "x baseline", ".2f"),
        ],
    )
    head = f"scene {result['scene']}, preset {result['preset']}, {result['steps']} steps per repeat"
    return "\n".join([head, t, *(f"note: {n}" for n in result["notes"])])


def plot(result: dict, path) -> None:
    """Each variant's cost per physics step relative to the torque-only baseline; atomic."""
    from magbots.bench import figure

    with figure(path, n_panels=1, size=(9.0, 4.2)) as (ax,):
        rows = result["rows"]
        ax.barh([r["variant"] for r in rows], [r["ratio"] for r in rows], color="C0")
        ax.axvline(1.0, lw=0.8, color="0.3")
        ax.invert_yaxis()
        for i, r in enumerate(rows):
            label = f" {r['ratio']:.2f}x, {r['us_per_step']:.0f} us"
            ax.annotate(label, (r["ratio"], i), va="center", fontsize=7)
        ax.set_xlim(0.0, 1.35 * max((r["ratio"] for r in rows), default=1.0))
        ax.set_xlabel("wall time per physics step / baseline")
        ax.set_title(f"cost of each effect on {result['scene']} ({result['preset']})", fontsize=10)
