"""Simulation against the paper's theory (Eq. 1-2) across beta at Bn = 6e-4 (Fig. 1e-f).

The configurations are the ones Eq. (1) and Eq. (2) describe exactly (magbots.theory):
- bending: one magnetic cell of length L = 10 T_c clamped at one end, the film bonded on
  its face (bilayer EI), field across it;
- folding: a rigid-ish magnetic cell of length L hinged to a short clamped cell through an
  A joint whose film hinge follows the paper's reading, k = E_f W T_f^3 / (12 l_h) with
  l_h = T_c^2 / L; here the cells are elastic (bilayer EI), so the simulation includes
  the cells' own bending, which the theory neglects.
Both run with no gravity and no contact, in the small-deflection limit: the simulator is
solved at the field where v is about EPS = 0.05 and scaled linearly to Bn = 6e-4 (the
ratio to a second solve at twice that field is reported as a check); the fold branch
measures theta / cos(theta) of the magnetic cell, which is exactly linear in B for a rigid
cell on a linear hinge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from magbots import theory
from magbots.design import Cell, Film, Joint, Structure
from magbots.materials import get_material
from magbots.physics import build
from magbots.scene import Arena, FieldSpec, Scene
from magbots.statics import StaticSolver

BN = 6e-4
BETAS = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.7, 8.0, 10.0, 15.0, 20.0)
EPS = 5e-2
CELL_MATERIAL, FILM_MATERIAL = "magnetic-pdms-20", "ecoflex-00-30"
T_CELL, WIDTH = 2e-3, 7e-3
CLAMP_CELL_LENGTH = 2e-3
#: Relative force-balance tolerance of the solves (the loads here are tiny by design).
THEORY_TOLERANCE = 1e-5
_NOT_CONVERGED: list[str] = []


@dataclass(frozen=True)
class TheoryRow:
    beta: float
    v_bend_theory: float
    v_bend_sim: float
    v_fold_theory: float
    v_fold_sim: float
    linearity_bend: float
    linearity_fold: float
    warnings: tuple[str, ...] = ()


def _scene(name: str, cells: tuple[Cell, ...], joints: tuple[Joint, ...], film: Film) -> Scene:
    return Scene(
        name=name,
        description="theory check",
        structure=Structure(cells, joints, film),
        arena=Arena(support="clamped"),
        field=FieldSpec(axes=("z",)),
        effects=frozenset({"magnetic-torque"}),
        preset="accurate",
    )


def _tip_deflection_over_L(scene: Scene, field_T: float, length: float, preset: str) -> float:
    """Tip deflection of the last cell over `length`, in the frame of the first cell's last
    segment (for the fold configuration this removes the short clamp cell's own bending)."""
    built = build(scene, preset)
    solver = StaticSolver(built)
    result = solver.solve(np.array([0.0, 0.0, field_T]), tolerance=THEORY_TOLERANCE)
    _NOT_CONVERGED.extend(
        [] if result.converged else [f"{scene.name}: {w}" for w in result.warnings]
    )
    last = built.segments[-1]
    d = solver.data
    tip = d.xpos[last.body_id] + d.xmat[last.body_id].reshape(3, 3)[:, 0] * last.length_m
    if built.scene.structure.n_cells == 1:  # the clamped cantilever: world frame
        return float(tip[2]) / length
    base = next(s for s in reversed(built.segments) if s.cell == 0)
    local = d.xmat[base.body_id].reshape(3, 3).T @ (tip - d.xpos[base.body_id])
    return float(local[2]) / length


def _tip_rotation(scene: Scene, field_T: float, preset: str) -> float:
    """theta / cos(theta) of the last segment relative to the first cell's last segment:
    exactly linear in B for a rigid cell turning against a linear hinge (k theta = m B cos
    theta), so the small-deflection limit needs no tiny field."""
    built = build(scene, preset)
    solver = StaticSolver(built)
    result = solver.solve(np.array([0.0, 0.0, field_T]), tolerance=THEORY_TOLERANCE)
    _NOT_CONVERGED.extend(
        [] if result.converged else [f"{scene.name}: {w}" for w in result.warnings]
    )
    d = solver.data
    last = built.segments[-1]
    base = next(s for s in reversed(built.segments) if s.cell == 0)
    rel = d.xmat[base.body_id].reshape(3, 3).T @ d.xmat[last.body_id].reshape(3, 3)[:, 0]
    theta = float(np.arctan2(rel[2], rel[0]))
    return theta / np.cos(theta)


def run(
    betas: tuple[float, ...] = BETAS, preset: str = "accurate"
) -> tuple[float, list[TheoryRow]]:
    cell_mat, film_mat = get_material(CELL_MATERIAL), get_material(FILM_MATERIAL)
    alpha = cell_mat.shear_modulus_Pa / film_mat.shear_modulus_Pa
    length = theory.BEND_LENGTH_OVER_CELL_THICKNESS * T_CELL
    field = theory.field_from_normalized(
        BN, cell_mat.magnetization_A_per_m, cell_mat.shear_modulus_Pa
    )
    rows = []
    for beta in betas:
        _NOT_CONVERGED.clear()
        film = Film(FILM_MATERIAL, T_CELL / beta)
        cell = Cell(CELL_MATERIAL, length, WIDTH, T_CELL, (1.0, 0.0))
        bend = _scene("theory-bend", (cell,), (), film)
        k_hinge = theory.film_hinge_stiffness(
            film_mat.youngs_modulus_Pa,
            WIDTH,
            film.thickness_m,
            theory.fold_hinge_length(T_CELL, length),
        )
        clamp = Cell(CELL_MATERIAL, CLAMP_CELL_LENGTH, WIDTH, T_CELL, None)
        fold = _scene(
            "theory-fold", (clamp, cell), (Joint("A", +1, fold_stiffness_Nm_per_rad=k_hinge),), film
        )
        v_bend, v_fold = (
            float(theory.v_bend(alpha, beta, BN)),
            float(theory.v_fold(alpha, beta, BN)),
        )
        eb, ef = min(1.0, EPS / v_bend), min(1.0, EPS / v_fold)  # keep v at about EPS
        vb = [_tip_deflection_over_L(bend, f * field, length, preset) / f for f in (eb, 2 * eb)]
        vf = [_tip_rotation(fold, f * field, preset) / f for f in (ef, 2 * ef)]
        rows.append(
            TheoryRow(
                beta,
                v_bend,
                vb[0],
                v_fold,
                vf[0],
                vb[1] / vb[0],
                vf[1] / vf[0],
                tuple(_NOT_CONVERGED),
            )
        )
    return alpha, rows
