"""A shaped setpoint profile: the convolution of a base profile with a shaper's impulse train,

    u(t) = sum_i A_i p(t - t_i),   p(s) = ``rest`` for s < 0 (before the move: at rest),

a :class:`srms_core.reduced.profiles.Profile`, so the simulator's drives take it as any other
(its breaks and jumps are the base profile's, shifted by every t_i).  With the amplitudes
positive and summing to 1 the shaped command stays within the base command's range, ends where
it ends (a rate slew turns the same angle) and lasts ``shaper.duration`` longer.
"""
from __future__ import annotations

import numpy as np

from ..model.validation import number
from ..reduced.profiles import Profile
from .shapers import Shaper

__all__ = ["ShapedProfile", "sample_profile"]


class ShapedProfile(Profile):
    """``base`` (a Profile) convolved with ``shaper`` (a Shaper); ``rest`` the value before t = 0."""

    def __init__(self, base: Profile, shaper: Shaper, rest: float = 0.0):
        if not isinstance(base, Profile):
            raise ValueError(f"base must be an srms_core.reduced.profiles.Profile, got {type(base).__name__}")
        if not isinstance(shaper, Shaper):
            raise ValueError(f"shaper must be an srms_core.shaping.shapers.Shaper, got {type(shaper).__name__}")
        self.base, self.shaper = base, shaper
        self.rest = number("rest value", rest)
        self._t = [float(t) for t in shaper.times]
        self._a = [float(a) for a in shaper.amplitudes]
        start_jump = base(0.0) != self.rest
        self.breaks = tuple(sorted({b + t for t in self._t for b in (0.0,) + tuple(base.breaks)}))
        self.jumps = tuple(sorted({b + t for t in self._t
                                   for b in tuple(base.jumps) + ((0.0,) if start_jump else ())}))

    def __call__(self, t):
        v = 0.0
        for ti, ai in zip(self._t, self._a):
            s = t - ti
            v += ai * (self.base(s) if s >= 0.0 else self.rest)
        return v

    def terms(self, t0, t1):
        """One term per impulse (Profile.terms): the base's piece shifted by t_i, or the rest
        value before t_i (t_i is a break, so the side holds over the interval)."""
        out = []
        mid = 0.5 * (t0 + t1)
        for ti, ai in zip(self._t, self._a):
            if mid - ti < 0.0:
                out.append((ai, ti, 0, (self.rest, 0.0, 0.0, 0.0)))
                continue
            p = self.base.piece(t0 - ti, t1 - ti)
            if p is None:
                return None
            out.append((ai, ti, p[0], p[1]))
        return out

    def extreme(self):
        """A bound of |value|: sum |A_i| max(|base|, |rest|) (the base's own with positive amplitudes)."""
        return float(sum(abs(a) for a in self._a) * max(self.base.extreme(), abs(self.rest)))

    @property
    def end(self) -> float:
        """Last break [s]: the shaped command is constant afterwards (for a base that is)."""
        return float(self.breaks[-1]) if self.breaks else self.shaper.duration


def sample_profile(profile: Profile, t_end: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, value) rows of ``profile`` from 0 to ``t_end`` [s] for a command file (linear between
    rows): every ``dt`` [s] and at each break, a jump as two rows at the same time (the value just
    before, then the value at it)."""
    t_end = number("t_end", t_end, 0.0, 1e7, unit="s")
    dt = number("dt", dt, 0.0, max(t_end, 1e-9), low_open=True, unit="s")
    grid = set(np.round(np.arange(0.0, t_end + 0.5 * dt, dt), 12).tolist()) | {float(b) for b in profile.breaks
                                                                                if 0.0 <= b <= t_end}
    jumps = {float(b) for b in profile.jumps}
    rows = []
    for t in sorted(grid):
        if t in jumps and t > 0.0:
            rows.append((t, profile(t - 1e-12 * max(1.0, t))))
        rows.append((t, profile(t)))
    a = np.array(rows)
    return a[:, 0], a[:, 1]
