"""Load protocols: force ramp (Fig. 5), step and hold, prescribed contact displacement.

A protocol is a sequence of `Segment`s, each a linear ramp of a scalar magnitude along a fixed
unit `direction` (compressive (0, 0, -1) by default; tensile (0, 0, 1)). Force protocols give
the contact force vector F(t); `DisplacementControl` (haptic mode, docs/MODEL.md §8.17) gives the
contact displacement u(t), the model reports the reaction. Hold segments may end early at
equilibrium (§4 tolerances).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from heatsim.errors import ParameterError

__all__ = ["Segment", "ForceRamp", "StepHold", "DisplacementControl", "Protocol"]


@dataclass(frozen=True)
class Segment:
    """Magnitude going linearly from `start` to `end` over `duration` s; kind ramp/hold/unload."""

    kind: str
    duration: float
    start: float
    end: float

    @property
    def rate(self) -> float:
        return 0.0 if self.duration == 0 else (self.end - self.start) / self.duration

    def value(self, tau: float) -> float:
        if self.duration == 0:
            return self.end
        s = min(max(tau / self.duration, 0.0), 1.0)
        return self.start + s * (self.end - self.start)


def _unit(direction) -> np.ndarray:
    d = np.asarray(direction, dtype=float).reshape(-1)
    n = float(np.linalg.norm(d)) if d.shape == (3,) else 0.0
    if d.shape != (3,) or not math.isfinite(n) or n == 0:
        raise ParameterError(f"direction: must be a non-zero 3-vector; got {direction!r}")
    return d / n


def _check(key, value, allow_zero=False):
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        rng = "[0, inf)" if allow_zero else "(0, inf)"
        raise ParameterError(f"{key}: allowed range {rng}; got {value!r}")
    return v


class Protocol:
    """Base: `segments`, `direction` (unit), `kind` ("force" | "displacement")."""

    kind = "force"
    segments: tuple[Segment, ...]
    direction: np.ndarray

    @property
    def duration(self) -> float:
        """Total duration in s."""
        return float(sum(s.duration for s in self.segments))

    @property
    def max_magnitude(self) -> float:
        """Largest |magnitude| over the protocol (N or m)."""
        return float(max(max(abs(s.start), abs(s.end)) for s in self.segments))

    def locate(self, t: float) -> tuple[int, float]:
        """(segment index, local time) of time t (the last segment past the end)."""
        t0 = 0.0
        for k, s in enumerate(self.segments):
            if t < t0 + s.duration or k == len(self.segments) - 1:
                return k, t - t0
            t0 += s.duration
        return len(self.segments) - 1, t - t0

    def magnitude(self, t: float) -> float:
        k, tau = self.locate(t)
        return self.segments[k].value(tau)

    def rate_at(self, t: float) -> float:
        k, _ = self.locate(t)
        return self.segments[k].rate

    def at(self, t: float) -> np.ndarray:
        """The force vector (N) or the contact displacement vector (m) at time t, (3,)."""
        return self.magnitude(t) * self.direction


def _ramp_segments(rate, peak, hold, unload):
    segs = [Segment("ramp", peak / rate, 0.0, peak)]
    if hold > 0:
        segs.append(Segment("hold", hold, peak, peak))
    if unload:
        segs.append(Segment("unload", peak / rate, peak, 0.0))
    return tuple(segs)


@dataclass(frozen=True)
class _Ramp(Protocol):
    """Ramp at constant `rate` to `peak`, optional hold (s) and unloading at the same rate;
    the quantity ramped (force or contact displacement) is set by the subclass's `kind`."""

    rate: float
    peak: float
    hold: float = 0.0
    unload: bool = False
    direction: np.ndarray = field(default=(0.0, 0.0, -1.0))

    def __post_init__(self):
        object.__setattr__(self, "rate", _check("rate", self.rate))
        object.__setattr__(self, "peak", _check("peak", self.peak))
        object.__setattr__(self, "hold", _check("hold", self.hold, allow_zero=True))
        object.__setattr__(self, "direction", _unit(self.direction))
        object.__setattr__(self, "segments",
                           _ramp_segments(self.rate, self.peak, self.hold, self.unload))


@dataclass(frozen=True)
class ForceRamp(_Ramp):
    """Force ramp at constant `rate` (N/s) to `peak` (N), optional hold (s) and unloading at the
    same rate (Fig. 5, §3 F6, §8.21)."""

    kind = "force"


@dataclass(frozen=True)
class StepHold(Protocol):
    """A force `force` (N, >= 0; zero allowed for the zero-load invariant) applied at t = 0 and
    held for `hold` s (§9)."""

    force: float
    hold: float
    direction: np.ndarray = field(default=(0.0, 0.0, -1.0))
    kind = "force"

    def __post_init__(self):
        object.__setattr__(self, "force", _check("force", self.force, allow_zero=True))
        object.__setattr__(self, "hold", _check("hold", self.hold))
        object.__setattr__(self, "direction", _unit(self.direction))
        object.__setattr__(self, "segments",
                           (Segment("hold", self.hold, self.force, self.force),))


@dataclass(frozen=True)
class DisplacementControl(_Ramp):
    """Prescribed contact displacement (haptic mode, §8.17): ramp at `rate` (m/s) to `peak` (m),
    optional hold and unloading; the model reports the reaction F_c = m a + gamma V + g_c."""

    kind = "displacement"
