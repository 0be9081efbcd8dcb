"""Named solver presets: discretization, timestep, integrator and solver settings.

The numbers are chosen from the accuracy-against-cost sweep (``magbots bench accuracy``);
see README "Accuracy and its cost". ``segments_per_cell`` is the number of rigid segments
a cell is cut into (half-length first and last segments: second-order convergence, see
MUJOCO4.md); ``timestep_s`` is the dynamics timestep; the static solve relaxes with its
own ``static_timestep_s`` and tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

from magbots.errors import InputError

Integrator = Literal["discrete", "implicitfast", "implicit", "Euler", "RK4"]
#: How a chain touches the substrate (``Preset.floor_contact``).
FLOOR_CONTACTS = ("shape", "edges")


@dataclass(frozen=True)
class Preset:
    name: str
    segments_per_cell: int
    timestep_s: float
    integrator: Integrator = "discrete"
    solver: Literal["Newton", "CG", "PGS"] = "Newton"
    iterations: int = 50
    static_timestep_s: float = 5e-4
    static_tolerance: float = 1e-6
    static_shape_tolerance_rad: float = 2e-4
    static_max_steps: int = 40_000
    #: beta of the magnetic stabilizer (magbots.physics.magnetic.add_stabilizer): damping
    #: beta h |m| |B| on each segment's pitch. 0.5 is the linear stability bound; 1 still
    #: diverged in the stress set (chains launched by +/-200 mT reversals), 2 passed all
    #: of it at every preset's timestep. 0 removes it (the explicit couple's limit,
    #: stable_timestep_s, then applies).
    magnetic_damping: float = 2.0
    #: h omega above which a segment's stabilizer damper is on (omega^2 = |m| |B| / I of the
    #: segment): half the single-segment explicit bound 2. Below it the couple runs plain,
    #: so at the paper's fields and the balanced and accurate steps nothing changes. The
    #: fast preset uses 0.5, which keeps a +/-30 mT square wave on the substrate finite there
    #: (a chain launched at hinge rates of hundreds of rad/s); at balanced, 0.5 would turn the
    #: dampers on in the crawler's regime (at 6 segments per cell its strain per cycle moved
    #: by 4-5 %): see README.
    magnetic_damping_onset: float = 1.0
    #: Fraction f of the ``discrete`` integrator's own damping taken back out of the
    #: elastomer's: rollouts give each hinge b = k (tau - f h) instead of b = k tau
    #: (:meth:`hinge_damping_time_s`). ``discrete`` is backward Euler in position: on a
    #: lightly damped mode it adds damping equal to a loss time of h (its metric is
    #: M + h D + h^2 K), and with f = 1 its hinge update is algebraically the same as
    #: ``implicitfast`` with b = k tau (M + h tau K on the left, -K q - tau K v on the right),
    #: while joint stops, contacts and the stabilizer keep discrete's unconditional
    #: stability. It removes the numerical damping of the slow (smooth) modes; the fast
    #: modes of a chain hitting the floor then keep less damping, so a crawler's gait at
    #: coarse steps moves with it (docs/dynamics.md: the sweep behind each preset's f).
    #: Only under ``discrete``; the result never goes below 0.
    damping_compensation: float = 0.0
    #: How the segments touch the substrate: "shape" (each segment's own box or capsule
    #: geom collides with the floor: 4 corner contacts per flat box) or "edges" (the chain is
    #: planar, so contact points in its y = 0 plane carry the same information: one point
    #: per edge line of the segment, the coincident edges of neighbouring segments inside a
    #: cell merged, i.e. 2 (n + 1) points per cell of which n + 1 touch when flat, against
    #: 4 n box corners). The point's normal force is then that of the corners it replaces,
    #: and so is its friction (mu N); its solimp makes it as stiff as they are together
    #: (physics.substrate.merged_solimp). Default "edges": statics within 0.07 %, the
    #: crawler's gait unchanged at balanced, 2.5x cheaper steps lying flat (docs/dynamics.md).
    floor_contact: Literal["shape", "edges"] = "edges"

    def hinge_damping_time_s(self, damping_time_s: float) -> float:
        """The loss time (s) to put on the hinges for a material loss time ``damping_time_s``
        under this preset (see ``damping_compensation``)."""
        if self.integrator != "discrete" or self.damping_compensation == 0.0:
            return float(damping_time_s)
        return max(float(damping_time_s) - self.damping_compensation * self.timestep_s, 0.0)

    def __post_init__(self) -> None:
        if not (isinstance(self.segments_per_cell, int) and 2 <= self.segments_per_cell <= 64):
            raise InputError("segments_per_cell", self.segments_per_cell, "an integer 2..64")
        for name in (
            "timestep_s",
            "static_timestep_s",
            "static_tolerance",
            "static_shape_tolerance_rad",
        ):
            v = getattr(self, name)
            if not (v > 0 and v < 1):
                raise InputError(name, v, "a number in (0, 1)")
        if not (isinstance(self.magnetic_damping, (int, float)) and 0.0 <= self.magnetic_damping < 100.0):
            raise InputError("magnetic_damping", self.magnetic_damping, "a number in [0, 100)")
        onset = self.magnetic_damping_onset
        if not (isinstance(onset, (int, float)) and 0.0 <= onset < 2.0):
            raise InputError("magnetic_damping_onset", onset, "a number in [0, 2) (h omega)")
        f = self.damping_compensation
        if not (isinstance(f, (int, float)) and not isinstance(f, bool) and 0.0 <= f <= 1.0):
            raise InputError("damping_compensation", f, "a number in [0, 1]")
        if self.floor_contact not in FLOOR_CONTACTS:
            raise InputError("floor_contact", self.floor_contact, '"shape" or "edges"')
        if self.integrator not in ("discrete", "implicitfast", "implicit", "Euler", "RK4"):
            raise InputError(
                "integrator", self.integrator, "discrete, implicitfast, implicit, Euler, RK4"
            )

    def with_(self, **changes: object) -> Preset:
        return replace(self, **changes)  # type: ignore[arg-type]


PRESETS: dict[str, Preset] = {
    "fast": Preset(
        "fast",
        segments_per_cell=4,
        timestep_s=1e-3,
        iterations=50,
        static_tolerance=1e-5,
        static_shape_tolerance_rad=2e-4,
        # its 1 ms step puts the crawler's fields at h omega 0.8-1.3, where the chain's
        # coupled modes need the dampers (a +/-30 mT square wave diverged at onset 1.0)
        magnetic_damping_onset=0.5,
    ),
    "balanced": Preset(
        "balanced",
        segments_per_cell=8,
        timestep_s=5e-4,
        iterations=50,
        static_shape_tolerance_rad=5e-5,
        # dynamic cantilever 9.6 % -> 3.3 %; f = 0.5 / 0.6 left 5.7 / 4.9 %, f = 1 2.4 % but the
        # crawler's gait at this step then jumped to a second attractor (14.7 % per cycle)
        damping_compensation=0.8,
    ),
    "accurate": Preset(
        "accurate",
        segments_per_cell=16,
        timestep_s=2.5e-4,
        # full compensation: dynamic cantilever 5.3 % -> 0.94 % (the 16-segment chain's own
        # spatial error is 0.38 %). It leaves the chain less damped where a +/-200 mT square
        # wave throws it into free flight at ~1e4 rad/s, which then diverged after 0.6 s with
        # the stabilizer's beta = 2 (finite with f = 0.9, or f = 1 and beta = 4: shipped; the
        # onset is unchanged, so at the paper's fields the stabilizer stays off)
        damping_compensation=1.0,
        magnetic_damping=4.0,
        iterations=100,
        static_tolerance=1e-8,
        static_shape_tolerance_rad=5e-5,
        static_max_steps=80_000,
    ),
}

DEFAULT_PRESET = "balanced"


def get_preset(name: str) -> Preset:
    if name not in PRESETS:
        raise InputError("preset", name, ", ".join(PRESETS))
    return PRESETS[name]
