"""Magnetic field profiles B(t): the paper's hand-made cycles as first-class objects.

A profile is an object with ``value(t) -> np.ndarray`` (shape (3,), tesla, world frame),
``value_mT(t)`` (the same in mT), ``period_s`` (``math.inf`` for a constant field) and
``phase(t)`` (fraction of the current cycle in [0, 1)). Profiles are piecewise linear in
time: smooth enough for every integrator, since the field changes over tens of ms and the
dynamics step is below 1 ms (the rollout engine updates the field once per control step).

Fields live along one world axis ("x" or "z", the axes a planar model can carry, see
:data:`magbots.scene.FIELD_AXES`). Sign convention: +z is up, so a positive z field points
upward.

The paper profile of each shipped locomotion scene is looked up by scene name in
:data:`PAPER_PROFILES` (``paper_profile(name)``); other modules register theirs with
:func:`register_paper_profile` (the swimmer module registers the swimmer scenes).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from magbots.errors import InputError

_AXES = {"x": 0, "z": 2}


def _finite(
    name: str,
    value: object,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        v = float(value)  # type: ignore[arg-type]
        ok = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        lo_s = "" if lo == -math.inf else f"{'>' if lo_open else '>='} {lo:g}"
        hi_s = "" if hi == math.inf else f"{'<' if hi_open else '<='} {hi:g}"
        rng = " and ".join(s for s in (lo_s, hi_s) if s)
        raise InputError(name, value, "a finite number" + (f" {rng}" if rng else ""))
    return float(value)  # type: ignore[arg-type]


def _axis(axis: object) -> int:
    if axis not in _AXES:
        raise InputError("axis", axis, '"x" or "z"')
    return _AXES[axis]  # type: ignore[index]


def _ramp_pulse(u: float, ramp: float) -> float:
    """A unit trapezoid on u in [0, 1): linear rise over ``ramp``, plateau, linear fall."""
    if u < 0.0 or u >= 1.0:
        return 0.0
    if ramp <= 0.0:
        return 1.0
    return min(1.0, u / ramp, (1.0 - u) / ramp)


class FieldProfile:
    """A uniform field along one axis as a function of time (the interface)."""

    period_s: float = math.inf
    axis: str = "z"

    def scalar_mT(self, t: float) -> float:
        """The signed field along ``axis`` at time t (s), in mT."""
        raise NotImplementedError(f"{type(self).__name__} must define scalar_mT(t)")

    def value(self, t: float) -> np.ndarray:
        """The field at time t (s): 3-vector in tesla, world frame."""
        out = np.zeros(3)
        out[_AXES[self.axis]] = self.scalar_mT(float(t)) * 1e-3
        return out

    def value_mT(self, t: float) -> np.ndarray:
        return self.value(t) * 1e3

    def phase(self, t: float) -> float:
        """Fraction of the current cycle elapsed at time t, in [0, 1) (0 if not periodic)."""
        if not math.isfinite(self.period_s):
            return 0.0
        return float((t / self.period_s) % 1.0)

    def samples_mT(self, times_s: np.ndarray) -> np.ndarray:
        """The signed axis field (mT) at each time, shape like ``times_s``."""
        return np.array([self.scalar_mT(float(t)) for t in np.ravel(times_s)]).reshape(np.shape(times_s))

    @property
    def peak_abs_mT(self) -> float:
        """The largest |B| the profile reaches (mT), e.g. to check it against a coil limit."""
        span = self.period_s if math.isfinite(self.period_s) else 1.0
        return float(np.max(np.abs(self.samples_mT(np.linspace(0.0, span, 2001)))))


@dataclass(frozen=True)
class ConstantField(FieldProfile):
    """A constant field ``B_mT`` (signed, mT) along ``axis``."""

    B_mT: float = 0.0
    axis: str = "z"

    def __post_init__(self) -> None:
        _finite("B_mT", self.B_mT)
        _axis(self.axis)

    def scalar_mT(self, t: float) -> float:
        return float(self.B_mT)


@dataclass(frozen=True)
class CrawlerCycle(FieldProfile):
    """The crawler's cycle (SPEC 2.3): energy storage, moving, recovery, rest.

    Within one period 1/frequency_hz, as fractions of it:

    - energy storage, ``storage_share``: the field ramps linearly from 0 to
      ``sign * peak_mT``; the joints fold (easy side) and the cells bend, storing energy;
    - moving, ``moving_share``: the field ramps linearly back to 0; the bent cells recover
      first, lie flat and grip while the folded joints open, so the body steps forward;
    - recovery, ``recovery_share``: a small pulse of the opposite sign,
      ``-sign * recovery_mT`` (trapezoid, a quarter of the phase up and down), that
      returns the whole body to flat;
    - rest: the remaining ``1 - storage - moving - recovery`` at zero field.

    Defaults and their reasoning: the paper gives the phases' order but not their timing.
    A slow storage ramp (50 %) keeps the body quasi-static while it folds, so it does not
    hop; a faster moving ramp (25 %) releases the stored energy quickly, which is what makes
    the bent cells snap flat and grip before the joints open; a recovery pulse of 15 % of the
    cycle at 3 mT (about a tenth of the 28 mT reference peak: "small") unfolds the last joint
    without bending the body the other way; 10 % rest lets the body settle before the next
    cycle. 1 Hz is a slow, quasi-static reference (the paper reaches its top speed by tuning
    frequency and magnitude). ``sign`` chooses the storage field direction: +1 stores with an
    upward (+z) field; which sign drives a scene forward is that scene's business (see
    :data:`PAPER_PROFILES`).
    """

    peak_mT: float = 28.0
    frequency_hz: float = 1.0
    storage_share: float = 0.5
    moving_share: float = 0.25
    recovery_mT: float = 3.0
    recovery_share: float = 0.15
    axis: str = "z"
    sign: int = +1

    def __post_init__(self) -> None:
        _finite("peak_mT", self.peak_mT, lo=0.0, lo_open=True, hi=1000.0)
        _finite("frequency_hz", self.frequency_hz, lo=0.0, lo_open=True, hi=1000.0)
        _finite("storage_share", self.storage_share, lo=0.0, lo_open=True, hi=1.0)
        _finite("moving_share", self.moving_share, lo=0.0, lo_open=True, hi=1.0)
        _finite("recovery_mT", self.recovery_mT, lo=0.0, hi=1000.0)
        _finite("recovery_share", self.recovery_share, lo=0.0, hi=1.0)
        total = self.storage_share + self.moving_share + self.recovery_share
        if total > 1.0 + 1e-12:
            raise InputError(
                "storage_share + moving_share + recovery_share",
                round(total, 12),
                "a sum <= 1 (the rest of the cycle is at zero field)",
            )
        _axis(self.axis)
        if self.sign not in (+1, -1) or isinstance(self.sign, bool):
            raise InputError("sign", self.sign, "+1 or -1")

    @property
    def period_s(self) -> float:  # type: ignore[override]
        return 1.0 / self.frequency_hz

    def phase_name(self, t: float) -> str:
        """ "storage", "moving", "recovery" or "rest" at time t."""
        u = self.phase(t)
        a = self.storage_share
        b = a + self.moving_share
        c = b + self.recovery_share
        if u < a:
            return "storage"
        if u < b:
            return "moving"
        if u < c:
            return "recovery"
        return "rest"

    def scalar_mT(self, t: float) -> float:
        u = self.phase(t)
        a = self.storage_share
        b = a + self.moving_share
        if u < a:
            level = u / a
        elif u < b:
            level = 1.0 - (u - a) / self.moving_share
        elif self.recovery_share > 0 and u < b + self.recovery_share:
            w = (u - b) / self.recovery_share
            return -self.sign * self.recovery_mT * _ramp_pulse(w, 0.25)
        else:
            level = 0.0
        return self.sign * self.peak_mT * level

    def reversed(self) -> CrawlerCycle:
        """The same cycle with every field sign flipped."""
        return CrawlerCycle(
            self.peak_mT,
            self.frequency_hz,
            self.storage_share,
            self.moving_share,
            self.recovery_mT,
            self.recovery_share,
            self.axis,
            -self.sign,
        )


SWIMMER_PHASES = ("negative_thrust", "positive_thrust", "glide")


@dataclass(frozen=True)
class SwimmerCycle(FieldProfile):
    """The frog swimmer's stroke (SPEC 2.5): negative thrust, positive thrust, glide.

    Within one period ``period_s`` (default 0.35 s: the paper's 7 cycles in 2.45 s), as
    fractions of it:

    - negative thrust, ``negative_thrust_share``: a positive field ``+thrust_mT`` (the legs
      fold, presenting little area: the recovery stroke, slightly negative thrust);
    - positive thrust, ``positive_thrust_share``: a negative field ``-power_mT`` (the legs
      bend, stiff and broad: the power stroke pushing water);
    - glide: the rest of the cycle at zero field.

    Each pulse is a trapezoid whose linear edges last ``ramp_share`` of its phase (keeps the
    field continuous for the integrator). ``cycles`` is the paper's stroke count and
    ``duration_s = cycles * period_s`` the length of a paper run; ``value(t)`` keeps cycling
    past it. Field magnitudes default to placeholders the swimmer calibration overrides.
    """

    thrust_mT: float = 20.0
    power_mT: float = 20.0
    period_s: float = 0.35  # type: ignore[assignment]
    negative_thrust_share: float = 0.3
    positive_thrust_share: float = 0.3
    ramp_share: float = 0.2
    cycles: int = 7
    axis: str = "z"

    def __post_init__(self) -> None:
        _finite("thrust_mT", self.thrust_mT, lo=0.0, hi=1000.0)
        _finite("power_mT", self.power_mT, lo=0.0, hi=1000.0)
        _finite("period_s", self.period_s, lo=0.0, lo_open=True, hi=3600.0)
        _finite("negative_thrust_share", self.negative_thrust_share, lo=0.0, lo_open=True, hi=1.0)
        _finite("positive_thrust_share", self.positive_thrust_share, lo=0.0, lo_open=True, hi=1.0)
        _finite("ramp_share", self.ramp_share, lo=0.0, hi=0.5)
        total = self.negative_thrust_share + self.positive_thrust_share
        if total > 1.0 + 1e-12:
            raise InputError(
                "negative_thrust_share + positive_thrust_share",
                round(total, 12),
                "a sum <= 1 (the rest of the cycle is the glide)",
            )
        if not isinstance(self.cycles, int) or isinstance(self.cycles, bool) or self.cycles < 1:
            raise InputError("cycles", self.cycles, "an integer >= 1")
        _axis(self.axis)

    @property
    def glide_share(self) -> float:
        return max(0.0, 1.0 - self.negative_thrust_share - self.positive_thrust_share)

    @property
    def duration_s(self) -> float:
        return self.cycles * self.period_s

    def phase_name(self, t: float) -> str:
        """ "negative_thrust", "positive_thrust" or "glide" at time t."""
        u = self.phase(t)
        if u < self.negative_thrust_share:
            return "negative_thrust"
        if u < self.negative_thrust_share + self.positive_thrust_share:
            return "positive_thrust"
        return "glide"

    def scalar_mT(self, t: float) -> float:
        u = self.phase(t)
        a = self.negative_thrust_share
        if u < a:
            return self.thrust_mT * _ramp_pulse(u / a, self.ramp_share)
        if u < a + self.positive_thrust_share:
            return -self.power_mT * _ramp_pulse((u - a) / self.positive_thrust_share, self.ramp_share)
        return 0.0


#: Scene name -> factory of its paper profile (keyword overrides go to the factory).
PAPER_PROFILES: dict[str, Callable[..., FieldProfile]] = {}


def register_paper_profile(scene_name: str, factory: Callable[..., FieldProfile]) -> None:
    """Make ``factory(**overrides)`` the paper profile of the scene ``scene_name``."""
    if not isinstance(scene_name, str) or not scene_name:
        raise InputError("scene_name", scene_name, "a non-empty string")
    PAPER_PROFILES[scene_name] = factory


def paper_profile(scene_name: str, **overrides: object) -> FieldProfile:
    """The paper's field profile of a scene, by scene name."""
    _ensure_registrations()
    if scene_name not in PAPER_PROFILES:
        raise InputError(
            "scene",
            scene_name,
            "a scene with a paper profile: " + ", ".join(sorted(PAPER_PROFILES)),
        )
    return PAPER_PROFILES[scene_name](**overrides)


#: Modules imported before a look-up so that they can register their scenes' profiles (the
#: swimmer env module registers the swimmer scenes; ``magbots.gym`` imports every env module).
PROFILE_PROVIDERS: list[str] = ["magbots.gym", "magbots.swimming"]


def _ensure_registrations() -> None:
    """Import the modules that register profiles for their own scenes, if present."""
    import importlib

    for module in PROFILE_PROVIDERS:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as e:
            if e.name != module:  # a real import error inside an existing module
                raise


@dataclass(frozen=True)
class CrawlerDirection:
    """How a crawler scene moves under its paper profile.

    Attributes:
        storage_sign: sign of the energy-storage field of the paper profile (+1: upward).
        forward_x: the world x direction (+1 / -1) the scene crawls in under that profile:
            the scene's "forward", along which ``magbots crawl`` reports progress.
    """

    storage_sign: int
    forward_x: int


#: The crawler scenes. "crawler" (-/+/+, cells magnetized +x, -x, +x, -x): an upward field
#: folds joints 0 and 1 towards their films (easy, sign(q) = side) and presses joint 2
#: against its blocked side, bending cells 2 and 3: that is the energy storage. Simulated, it
#: then crawls towards -x (cell 0's end leading); a downward storage field folds only joint 2
#: and goes nowhere (under 0.2 % per cycle), as a one-way crawler should. "dual-crawler"
#: (+/-/-/+) is mirror symmetric, so flipping the field mirrors its motion; +x is named its
#: forward with an upward storage field by convention (magbots/locomotion.py reports both).
CRAWLERS: dict[str, CrawlerDirection] = {
    "crawler": CrawlerDirection(storage_sign=+1, forward_x=-1),
    "dual-crawler": CrawlerDirection(storage_sign=+1, forward_x=+1),
}


def _crawler_factory(scene_name: str, default_peak_mT: float) -> Callable[..., FieldProfile]:
    def make(**overrides: object) -> FieldProfile:
        kw: dict[str, object] = {
            "peak_mT": default_peak_mT,
            "sign": CRAWLERS[scene_name].storage_sign,
        }
        kw.update(overrides)
        return CrawlerCycle(**kw)  # type: ignore[arg-type]

    return make


register_paper_profile("crawler", _crawler_factory("crawler", 28.0))
register_paper_profile("dual-crawler", _crawler_factory("dual-crawler", 30.0))
