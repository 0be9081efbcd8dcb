"""`magbots reference SCENE --field-mt B`: the finite-element continuum reference of a scene
at one field (issue 9; needs the optional extra ``pip install -e ".[fe]"``).

Prints the keys of ``magbots static --json`` (amplitude_mm, shape_mm, strain_energy_mJ,
magnetic_energy_mJ, mode, joint_modes, converged, warnings, wall_s) plus ``mesh``
{elements, nodes, dofs, element, plane}, ``load_steps``, ``newton_iterations``,
``force_residual``, ``joint_turning_deg`` and ``fixed_dof_reaction_N``; ``stable`` (the final
tangent positive definite on the free dofs), ``snap_throughs`` (each snap the pseudo-transient
relaxation crossed, and each unstable balance it left: field_mT, kind "limit point" or
"instability", energy_released_mJ, largest_jump_mm, pseudo_steps),
``cell_overlap_mm`` and ``film_overlap_mm`` (what the contact does not hold apart). A solve
that does not converge prints nulls for every measure, says why in ``warnings`` and exits
with status 1.

A closed ring (ring-outside, ring-inside; issue 10) is meshed by magbots.reference.ring, its
field along the scene's drive axis, and prints ``scene``, ``field_mT``, ``area_ratio``,
``strain_energy_mJ``, ``magnetic_energy_mJ``, ``joint_turning_deg``, ``shape_mm`` (the cells'
mid-lines), ``converged``, ``stable``, ``load_steps``, ``newton_iterations``,
``snap_throughs``, ``cell_overlap_mm``, ``film_overlap_mm``, ``fixed_dof_reaction_N``,
``warnings``, ``wall_s`` and ``mesh`` {elements, dofs, plane}; ``--inside-corner`` reads its
inside-film corners. A lattice is refused (exit 2).
"""

from __future__ import annotations

import argparse
import time

from magbots.commands._common import check_output_path, emit, field_mT, positive_float
from magbots.errors import MagbotsError
from magbots.scene import load_scene

NAME = "reference"
HELP = "finite-element continuum reference of a chain or a ring at a fixed field (mT; needs .[fe])"
PLANES = ("plane-stress", "plane-strain")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="a scene name (magbots scenes) or a path to a .toml file")
    parser.add_argument("--field-mt", type=field_mT, required=True,
                        help="field in mT: along +z for a chain, along the scene's drive axis for a ring")
    parser.add_argument(
        "--plane", choices=PLANES, default="plane-stress", help="2D idealization (default plane-stress)"
    )
    parser.add_argument(
        "--refine",
        type=positive_float,
        default=1.0,
        help="mesh refinement factor: element sizes / r (default 1)",
    )
    parser.add_argument(
        "--penalty",
        type=positive_float,
        default=None,
        help="contact penalty factor, k = p E_c W per node (default 1000)",
    )
    parser.add_argument(
        "--inside-corner", choices=("mitre", "notch"), default="mitre",
        help="a ring's inside-film corners: mitre (the reduced model's stop at rest, default) or notch",
    )
    parser.add_argument("--json", action="store_true", help="print the JSON result")
    parser.add_argument(
        "--out", metavar="F.json", default=None, help="also write the JSON result to this file (atomically)"
    )


def human_summary(p: dict) -> str:
    mesh = p["mesh"]
    if "area_ratio" in p:  # a ring
        head = (f"{p['scene']} at {p['field_mT']:+.3g} mT (FE ring, {mesh['plane']}, "
                f"{mesh['elements']} elements, {mesh['dofs']} dofs)")
        if not p["converged"]:
            return "\n".join([head, "  NOT CONVERGED: no answer"]
                             + [f"  warning: {w}" for w in p["warnings"]])
        e = p["strain_energy_mJ"]
        lines = [head, f"  area ratio {p['area_ratio']:.4f}",
                 f"  strain energy {e['total']:.4f} mJ (film {e['film']:.4f}, cells {e['cells']:.4f}), "
                 f"magnetic {p['magnetic_energy_mJ']:.4f} mJ",
                 f"  converged in {p['load_steps']} load steps, {p['newton_iterations']} Newton "
                 f"iterations, {p['wall_s']:.2f} s"]
        return "\n".join(lines + [f"  warning: {w}" for w in p["warnings"]])
    head = (
        f"{p['scene']} at {p['field_mT']:+.3g} mT (FE, {mesh['plane']}, "
        f"{mesh['elements']} elements, {mesh['dofs']} dofs)"
    )
    if not p["converged"]:
        return "\n".join([head, "  NOT CONVERGED: no answer"] + [f"  warning: {w}" for w in p["warnings"]])
    e = p["strain_energy_mJ"]
    lines = [
        head,
        f"  {p['mode']}, amplitude {p['amplitude_mm']:.3f} mm",
        f"  strain energy {e['total']:.4f} mJ (film {e['film']:.4f}, cells {e['cells']:.4f}), "
        f"magnetic {p['magnetic_energy_mJ']:.4f} mJ",
        f"  converged in {p['load_steps']} load steps, {p['newton_iterations']} Newton iterations, "
        f"{p['wall_s']:.2f} s",
    ]
    return "\n".join(lines + [f"  warning: {w}" for w in p["warnings"]])


def run(args: argparse.Namespace) -> int:
    check_output_path(args.out, "--out")
    if args.out and not args.out.endswith(".json"):
        raise MagbotsError(f"--out {args.out!r} is invalid; allowed: a file name ending in .json")
    if args.refine > 8:
        raise MagbotsError(f"--refine {args.refine!r} is invalid; allowed: a number in (0, 8]")
    scene = load_scene(args.scene)
    if scene.structure.lattice is not None:
        raise MagbotsError(f"scene {scene.name!r} is a lattice; allowed: an open chain or one closed ring "
                           "(the FE reference meshes no lattice)")
    try:
        from magbots.reference.contact import PENALTY
        from magbots.reference.mesh import MeshParams
        from magbots.reference.model import ReferenceModel, reference_point
        from magbots.reference.ring import RingReference, field_T, ring_point
    except ImportError as e:
        raise MagbotsError(
            f"magbots reference needs the optional extra: pip install -e '.[fe]' ({e})"
        ) from None
    t0 = time.perf_counter()
    mesh, penalty = MeshParams().refined(args.refine), args.penalty or PENALTY
    if scene.structure.closed:
        try:
            model = RingReference(scene.structure, plane=args.plane, mesh=mesh, penalty=penalty,
                                  inside_corner=args.inside_corner)
        except ValueError as e:
            raise MagbotsError(f"scene {scene.name!r}: {e}") from None
        sol = model.solve(field_T(scene.field.drive_axis, args.field_mt))
        point = {"scene": scene.name, **ring_point(model, sol, args.field_mt, t0)}
    else:
        model = ReferenceModel.from_scene(scene, plane=args.plane, mesh=mesh, penalty=penalty)
        sol = model.solve((0.0, args.field_mt * 1e-3))
        point = reference_point(model, sol, scene.name, t0)
    if args.out:
        from magbots.io import atomic_write_json

        atomic_write_json(args.out, point)
    emit(point, args.json, None if args.json else human_summary(point))
    return 0 if point["converged"] else 1
