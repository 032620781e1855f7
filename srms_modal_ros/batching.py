"""Stepping of the simulator node (no rclpy): :class:`Stepper` advances the core in whole
clock steps, and :class:`FreeRunBatches` says, at real_time_factor 0, how many publish
periods one executor turn integrates in one call of the core.

A call of the core ends its last integrator step on the call's end, so the batch
boundaries shape the error-controlled steps: the results differ from one batch pattern
to another by up to the integration tolerance (measured on the 1 t slew of
test/ros/test_sim_node.py: up to 1.4e-3 of the range of a locked joint's rate, which
carries the joint-spring modes above the cut-off that the error control leaves
unresolved). Adapted to the wall time a batch takes, they follow the machine's load;
``periods > 0`` fixes them, so that a run is reproducible from its commands.
"""
from __future__ import annotations

import time

import numpy as np

__all__ = ["FreeRunBatches", "Stepper", "WALL_BUDGET"]

#: adaptive batches: wall time [s] one executor turn's batch should take (commands and
#: services wait at most about this long)
WALL_BUDGET = 0.02


class FreeRunBatches:
    """Publish periods per batch: ``periods`` (1..max_periods) exactly, or with
    ``periods`` 0 as many as took about ``wall_budget`` seconds in the last batch (from 1,
    at most ``max_periods``: the publishers' queue depth, so that a subscriber of that
    depth served between turns misses no message)."""

    def __init__(self, max_periods: int, periods: int = 0, wall_budget: float = WALL_BUDGET):
        if not 0 <= periods <= max_periods:
            raise ValueError(f"free_run.periods must be in [0, {max_periods}], got {periods}")
        self.max_periods, self.periods, self.wall_budget = max_periods, periods, wall_budget
        self.adapted = 1  # periods of the next adaptive batch

    @property
    def size(self) -> int:
        """Publish periods of the next batch."""
        return self.periods or self.adapted

    def plan(self, substeps: int, to_publication: int, step: float, sim_time: float):
        """(steps per period, duration [s], sample times [s]) of the next batch from
        ``sim_time``: the first period ends at the next publication (``to_publication``
        steps), each other is ``substeps`` steps; a sample at every period's end."""
        counts = [to_publication] + [substeps] * (self.size - 1)
        offsets = np.cumsum(counts)
        return counts, step * float(offsets[-1]), sim_time + step * offsets

    def took(self, wall: float, periods: int) -> None:
        """The last batch of ``periods`` periods took ``wall`` seconds: adapt the next one."""
        self.adapted = max(1, min(self.max_periods, int(self.wall_budget * periods / max(wall, 1e-9))))


class Stepper:
    """Advances a core simulator in whole steps of a :class:`srms_modal_ros.pacing.SimClock`
    (no rclpy): ``publish(state, shape)`` at every publication (state ``None``: the present
    one; ``shape`` False within a free-run batch),
    ``on_fault(reason)`` if the core raises (the caller pauses), the steps' wall time counted
    in ``diag`` (:class:`srms_modal_ros.sim_diagnostics.SimDiagnostics`)."""

    def __init__(self, clock, diag, publish, on_fault, perf_counter=time.perf_counter):
        self.clock, self.diag, self._publish, self._on_fault, self._now = clock, diag, publish, on_fault, perf_counter

    def _core(self, sim, dt, sample_times=None):
        """(True, sim.advance(dt, sample_times)), or (False, None) after on_fault."""
        try:
            return True, sim.advance(dt, sample_times)
        except Exception as e:  # noqa: BLE001 -- integration failure: stop, say why, keep serving
            self._on_fault(f"integration failed at t = {self.clock.t_ns * 1e-9:.6g} s: {type(e).__name__}: {e}")
            return False, None

    def advance(self, sim, n: int) -> bool:
        """n clock steps up to (at most) the next publication, in one call of the core
        (its integrator takes its own steps inside); False if the core fails."""
        t0 = self._now()
        if not self._core(sim, n * self.clock.step)[0]:
            return False
        if self.clock.advance(n):
            self._publish(None, True)
        self.diag.stepped(n, self._now() - t0)
        return True

    def free_run(self, sim, batches: FreeRunBatches) -> bool:
        """real_time_factor 0: one batch of publish periods in one call of the core, their
        states read out together and published in order; False if the core fails."""
        t0, c = self._now(), self.clock
        counts, dt, samples = batches.plan(c.substeps, c.to_publication, c.step, sim.time)
        ok, states = self._core(sim, dt, samples)
        if not ok:
            return False
        for n, st in zip(counts, states):
            c.advance(n)
            self._publish(st, False)
        wall = self._now() - t0
        self.diag.stepped(sum(counts), wall)
        batches.took(wall, len(counts))
        return True

    def tick(self, sim, pacer, batches, wall: float) -> bool:
        """One turn of the tick timer at wall time ``wall``: a free-run batch without a
        pacer (real_time_factor 0), else the steps due, at most up to the next publication
        (commands and calls are served between periods even when the simulation runs behind);
        True if a free-run batch was published."""
        if pacer is None:
            return self.free_run(sim, batches)
        n = min(pacer.due(wall), self.clock.to_publication)
        pacer.took(n)
        self.advance(sim, n)
        return False
