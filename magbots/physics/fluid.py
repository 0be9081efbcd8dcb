"""Effect "fluid": the drag, lift and added-mass forces of a quiescent fluid (the swimmer).

Model choice: MuJoCo's ellipsoid model (``fluidshape="ellipsoid"``), not the inertia-box
model. At the swimmer's scale (cells 7.5 x 3.5 x 1 mm, speeds 0.05-0.3 m/s in water) the
Reynolds number Re = v L / nu is 400-2000: quadratic (form) drag dominates the linear
(Stokes) term by 30-100x (0.5 rho C_d A v^2 = 1.6e-4 N against 3 pi mu d v = 5e-6 N at
0.1 m/s on one cell), so what matters is the orientation dependence of the quadratic drag:
a leg swept broadside pushes water, a folded leg moving edge-on barely does. The
inertia-box model fixes C_d = 1 on every face of every body, so a chain of n segments per
cell moving along its length meets n blunt end faces per cell (on the swimmer: 24 end faces
of 3.5 mm^2, about as much as the whole broadside area of 105 mm^2) and cannot be told
otherwise. The ellipsoid model has per-geom coefficients with a physical meaning (blunt and
slender drag, angular drag, Kutta and Magnus lift) and an added-mass term, so each segment
carries a fluid-only ellipsoid "proxy" geom (massless, no contact, hidden, group 4):

- its in-plane semi-axes match the segment's broadside area, pi r_x r_y = l W (r_i =
  sqrt(4 / pi) times the half-sizes), so the blunt force is C_blunt rho (l W) v^2, i.e. a
  conventional drag coefficient C_d = 2 C_blunt on the true plate area;
- its thickness semi-axis is T / (2 sqrt(pi) n) (n segments per cell): interior segments of
  a plate are shielded by their neighbours, so the segments' frontal areas add up to half
  an end face per cell (W T / 2; the swimmer's four cells: its two real end faces) instead
  of n end faces per cell. A chain moving edge-on then feels 14 % of its broadside drag
  (hand estimate for a 31 x 3.5 x 1 mm plate: two end faces at C_d ~ 1 plus Blasius skin
  friction, 11 %);
- C_slender is skin friction, the one place the viscosity enters: Blasius, C_f = 1.328 /
  sqrt(Re) on both faces, Re = rho v L / mu with the cell length L and v = 0.1 m/s (water,
  7.5 mm cells: Re = 750, C_slender = C_f = 0.048), the drag of a plate moving in its plane;
- MuJoCo's own viscous term (``option viscosity``) is switched off (0): it is the Stokes drag
  6 pi mu r v of an equivalent sphere per body, a low-Re law; summed over 24 independent
  segment spheres it would add 12 % to the broadside drag and double the edge-on drag at
  5 cm/s, where the real viscous share is already in C_d and C_slender;
- C_blunt = 0.6: a flat plate broadside at Re ~ 1e3 has C_d ~ 1.2 (aspect ratio 1-5: C_d
  1.1-1.3, Hoerner, "Fluid-dynamic drag"); not fitted (a scene may override it with
  ``[arena] fluid_blunt_drag``);
- angular drag, Kutta and Magnus lift keep MuJoCo's defaults (1.5, 1.0, 1.0);
- added mass: MuJoCo's ellipsoid model keeps only the velocity-dependent added-mass terms,
  not -m_A dv/dt (checked: a plate released in water accelerates at exactly
  (1 - rho_f / rho_b) g). In water that term matters: a strip of width W moving broadside
  carries rho pi W^2 / 4 per unit length (potential flow), 2.35x the swimmer cells' own
  mass. It is added here as mass on the proxy geom (ADDED_MASS_FRACTION of the strip value,
  at the segment's centre, so isotropic: right for the broadside motions that carry the
  thrust, an overestimate for motion in the plate's own plane), and the added mass feels no
  gravity: :mod:`magbots.physics.buoyancy` compensates its weight exactly.

Forces at this scale are well above double-precision underflow: one segment (1.5 x 3.5 mm)
moving broadside at 0.1 m/s feels ~6e-6 N (tests/test_fluid.py checks the computed force
against the hand estimate 0.5 rho C_d A v^2 and that it opposes the motion and grows as v^2).

Buoyancy is not part of either MuJoCo fluid model: see :mod:`magbots.physics.buoyancy`.
"""

from __future__ import annotations

import math

import mujoco

from magbots.scene import Arena

#: Blunt drag coefficient of the ellipsoid model (C_d = 2 C_blunt = 1.2 on the plate area: a
#: flat plate broadside at Re ~ 1e3). Not fitted.
DEFAULT_BLUNT_DRAG = 0.6
#: Reference speed of the Reynolds number behind the skin-friction coefficient (m/s).
REFERENCE_SPEED_M_S = 0.1
ANGULAR_DRAG = 1.5
#: Fraction of the broadside strip added mass rho pi W^2 / 4 per length given to each segment
#: (isotropic, see the module docstring): the potential-flow value, not fitted.
ADDED_MASS_FRACTION = 1.0
KUTTA_LIFT = 1.0
MAGNUS_LIFT = 1.0
PROXY_GROUP = 4
_AREA_MATCH = math.sqrt(4.0 / math.pi)


def blunt_drag(arena: Arena) -> float:
    return DEFAULT_BLUNT_DRAG if arena.fluid_blunt_drag is None else arena.fluid_blunt_drag


def slender_drag(arena: Arena, cell_length_m: float) -> float:
    """Blasius skin friction 1.328 / sqrt(Re) of a plate of the cell's length (see the docstring);
    capped at 1 (Re < 2: not a regime this model is meant for)."""
    if arena.fluid_viscosity_Pa_s == 0.0:
        return 0.0
    re = arena.fluid_density_kg_per_m3 * REFERENCE_SPEED_M_S * cell_length_m / arena.fluid_viscosity_Pa_s
    return min(1.0, 1.328 / math.sqrt(re))


def fluid_coefficients(arena: Arena, cell_length_m: float) -> list[float]:
    """[blunt, slender, angular, Kutta, Magnus]: MuJoCo's ``fluidcoef`` order."""
    return [blunt_drag(arena), slender_drag(arena, cell_length_m), ANGULAR_DRAG, KUTTA_LIFT, MAGNUS_LIFT]


def proxy_semi_axes(length_m: float, width_m: float, thickness_m: float,
                    segments_per_cell: int) -> list[float]:
    """The fluid ellipsoid of one segment (see the module docstring), m."""
    return [_AREA_MATCH * length_m / 2.0, _AREA_MATCH * width_m / 2.0,
            thickness_m / (2.0 * math.sqrt(math.pi) * segments_per_cell)]


def strip_added_mass_kg(fluid_density: float, length_m: float, width_m: float) -> float:
    """Potential-flow added mass of a plate strip moving broadside: rho pi W^2 / 4 per length."""
    return fluid_density * math.pi * width_m**2 / 4.0 * length_m


def add(spec: mujoco.MjSpec, segment_geoms: list[mujoco.MjsGeom], arena: Arena,
        segments_per_cell: int, cell_length_m: float,
        added_mass_fraction: float | None = None) -> dict[str, float]:
    """Set the fluid's density and give every segment its fluid proxy carrying the added
    mass; returns body name -> added mass (kg), for the gravity compensation."""
    fraction = ADDED_MASS_FRACTION if added_mass_fraction is None else added_mass_fraction
    spec.option.density = arena.fluid_density_kg_per_m3
    spec.option.viscosity = 0.0  # see the docstring: viscosity enters through skin friction
    coefs = fluid_coefficients(arena, cell_length_m)
    added: dict[str, float] = {}
    for geom in segment_geoms:
        body_name = geom.name.removesuffix("_geom")
        body = spec.body(body_name)
        half_length, half_width, half_thickness = (float(x) for x in geom.size)
        name = f"{body_name}_fluid"
        axes = proxy_semi_axes(2 * half_length, 2 * half_width, 2 * half_thickness, segments_per_cell)
        mass = fraction * strip_added_mass_kg(arena.fluid_density_kg_per_m3, 2 * half_length, 2 * half_width)
        volume = 4.0 / 3.0 * math.pi * axes[0] * axes[1] * axes[2]
        proxy = body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
            size=axes,
            pos=list(geom.pos),
            density=mass / volume,  # the added mass (0: the body's inertia stays the box's)
            contype=0,
            conaffinity=0,
            group=PROXY_GROUP,
            rgba=[0.3, 0.6, 0.9, 0.0],
        )
        proxy.fluid_ellipsoid = 1.0
        proxy.fluid_coefs[:] = coefs
        added[body_name] = mass
    return added
