"""Time of the simulator node (no rclpy): the simulation clock in whole integration steps,
wall-clock pacing at a real-time factor, the tick timer's period and the decimation of
``~/arm_shape``. Wall times are arguments, so that all of it is testable without a clock."""
from __future__ import annotations

import math

__all__ = ["substeps_per_period", "SimClock", "Pacer", "tick_period", "ShapeSchedule"]


def substeps_per_period(publish_rate: float, step: float) -> int:
    """Integration steps per publish period; ValueError unless a whole number."""
    n = (1.0 / publish_rate) / step
    k = round(n)
    if k < 1 or abs(n - k) > 1e-9 * max(1.0, n):
        raise ValueError(f"1/publish_rate = {1.0 / publish_rate:g} s must be a whole number of "
                         f"integration_step = {step:g} s (got {n:.6g} steps)")
    return k


class SimClock:
    """Simulated time in integer nanoseconds, advanced in whole steps of ``step`` seconds,
    with a publication every ``substeps`` steps (``1/publish_rate``)."""

    def __init__(self, step: float, publish_rate: float):
        self.t_ns, self.since_pub = 0, 0
        self.configure(step, publish_rate)

    def configure(self, step: float, publish_rate: float) -> None:
        """New step or rate (ValueError unless 1/publish_rate is a whole number of steps);
        the steps taken since the last publication are kept modulo the new period."""
        self.substeps = substeps_per_period(publish_rate, step)
        self.step, self.step_ns = step, round(step * 1e9)
        self.since_pub %= self.substeps

    @property
    def to_publication(self) -> int:
        """Steps to the next publication (1..substeps)."""
        return self.substeps - self.since_pub

    def advance(self, n: int) -> bool:
        """n steps on; True if that reached a publication (at most up to it)."""
        self.t_ns += n * self.step_ns
        self.since_pub += n
        if self.since_pub >= self.substeps:
            self.since_pub = 0
            return True
        return False

    def restart(self) -> None:
        self.t_ns, self.since_pub = 0, 0


def tick_period(publish_rate: float, rtf: float) -> float:
    """Wall period [s] of the node's tick timer: 0 (every executor turn) as fast as possible
    (rtf 0), else one publish period of wall time, within [1 ms, 100 ms]."""
    return 0.0 if rtf == 0 else min(max(1.0 / (publish_rate * rtf), 1e-3), 0.1)


class Pacer:
    """How many fixed steps are due at a wall time for a real-time factor.

    Simulated time is advanced only in whole steps; timer jitter changes how many
    are taken per tick, never their size.  When more than ``max_lag`` wall seconds
    behind (a stall, or a simulation slower than asked), the lag is dropped and
    counted in ``overruns`` instead of bursting."""

    def __init__(self, step: float, rtf: float, max_lag: float = 0.25):
        self.step, self.rtf, self.max_lag = step, rtf, max_lag
        self.overruns = 0
        self._wall0 = None
        self._done = 0

    def restart(self, wall: float) -> None:
        self._wall0, self._done = wall, 0

    def due(self, wall: float) -> int:
        if self.rtf <= 0.0:
            raise ValueError("as fast as possible: no pacing")
        if self._wall0 is None:
            self.restart(wall)
        target = int(math.floor((wall - self._wall0) * self.rtf / self.step + 1e-9))
        n = target - self._done
        if n * self.step > self.max_lag * self.rtf:  # more than max_lag behind: drop the lag
            self.overruns += 1
            self.restart(wall)
            return 0
        return max(n, 0)

    def took(self, n: int) -> None:
        self._done += n


class ShapeSchedule:
    """When ``~/arm_shape`` is due: every 1/rate of simulated time (at publication times,
    so within half a step), and with ``wall_cap`` at most 2 rate per wall second (faster
    than real time, a display needs no more). rate 0: never."""

    def __init__(self):
        self.last_ns, self.last_wall = None, -math.inf

    def due(self, rate: float, t_ns: int, step_ns: int, wall: float, wall_cap: bool = False) -> bool:
        """True (and recorded as sent) if a shape is due at sim time ``t_ns``, wall time ``wall``."""
        if rate <= 0:
            return False
        due = self.last_ns is None or t_ns < self.last_ns \
            or t_ns - self.last_ns >= round(1e9 / rate) - step_ns // 2
        if due and (not wall_cap or wall - self.last_wall >= 0.5 / rate):
            self.last_ns, self.last_wall = t_ns, wall
            return True
        return False
