"""The simulator node's plain parts without a ROS graph (no context, no executor): its
clock, pacing, ~/arm_shape schedule, free-run batches, stepping, rebuilds and
/diagnostics content, driven with given wall times and stand-in simulators."""
import threading

import numpy as np
import pytest

from srms_core import default_model
from srms_modal_ros.batching import FreeRunBatches, Stepper
from srms_modal_ros.pacing import Pacer, ShapeSchedule, SimClock, tick_period
from srms_modal_ros.rebuild import REBUILD, Rebuilder, build_key, integrator_steps
from srms_modal_ros.sim_diagnostics import ERROR, OK, WARN, SimDiagnostics
from srms_modal_ros.sim_support import SIM_PARAMS

VALUES = {p.name: p.default for p in SIM_PARAMS}


def test_clock_counts_whole_steps_and_publications():
    c = SimClock(0.002, 100.0)                       # 5 steps per 10 ms period
    assert (c.substeps, c.step_ns, c.to_publication) == (5, 2_000_000, 5)
    published = [c.advance(n) for n in (2, 3, 5, 1, 4)]
    assert published == [False, True, True, False, True]
    assert c.t_ns == 15 * 2_000_000 and c.since_pub == 0
    c.advance(3)
    c.configure(0.001, 500.0)                        # 2 steps per period: 3 taken, kept modulo 2
    assert (c.substeps, c.since_pub, c.to_publication) == (2, 1, 1)
    with pytest.raises(ValueError, match="whole number"):
        c.configure(0.003, 100.0)
    c.restart()
    assert (c.t_ns, c.since_pub) == (0, 0)


def test_pacer_steps_follow_wall_time_and_drop_a_lag():
    p = Pacer(0.01, 2.0, max_lag=0.25)               # 2x real time: 200 steps per wall second
    p.restart(100.0)
    assert p.due(100.0) == 0
    n = p.due(100.0501)                              # 50.1 ms: 10 steps due
    assert n == 10
    p.took(4)
    assert p.due(100.0501) == 6                      # what was not taken stays due
    p.took(6)
    assert p.due(100.9) == 0 and p.overruns == 1     # 0.85 s behind > 0.25 s: dropped, counted
    assert p.due(100.905) == 1                       # from the new origin
    with pytest.raises(ValueError):
        Pacer(0.01, 0.0).due(1.0)


def test_tick_period():
    assert tick_period(100.0, 0.0) == 0.0
    assert tick_period(100.0, 1.0) == pytest.approx(0.01)
    assert tick_period(1000.0, 30.0) == 1e-3 and tick_period(1.0, 0.5) == 0.1   # clamped


def test_shape_schedule_in_sim_time_and_capped_in_wall_time():
    s = ShapeSchedule()
    assert not s.due(0.0, 0, 10_000_000, 0.0)        # rate 0: never
    step = 10_000_000
    sent = [t for t in range(0, 1_000_000_001, step) if s.due(10.0, t, step, wall=t * 1e-9)]
    assert sent == list(range(0, 1_000_000_001, 100_000_000))    # every 1/rate of sim time
    s = ShapeSchedule()                              # 10x faster than real time, capped at 2 rate
    sent = [t for t in range(0, 2_000_000_001, step) if s.due(10.0, t, step, wall=t * 1.01e-10, wall_cap=True)]
    assert sent == list(range(0, 2_000_000_001, 500_000_000))   # one per 50 ms of wall time at most
    assert s.due(10.0, 0, step, wall=1.0, wall_cap=True)        # time went back (a reset): due


def test_free_run_batches_fixed_or_adapted_to_wall_time():
    b = FreeRunBatches(10, periods=4)
    counts, dt, samples = b.plan(substeps=2, to_publication=1, step=0.005, sim_time=1.0)
    assert counts == [1, 2, 2, 2] and dt == pytest.approx(0.035)
    assert samples == pytest.approx([1.005, 1.015, 1.025, 1.035])
    b.took(1.0, 4)
    assert b.size == 4                               # fixed: wall time changes nothing
    a = FreeRunBatches(10)
    assert a.size == 1
    for wall, periods, expected in [(0.005, 1, 4), (0.001, 4, 10), (0.03, 10, 6), (1.0, 6, 1)]:
        a.took(wall, periods)
        assert a.size == expected                    # periods in 20 ms at the last batch's pace
    with pytest.raises(ValueError, match="free_run.periods"):
        FreeRunBatches(10, periods=11)


class FakeSim:
    """A stand-in for srms_core.sim.simulator.Simulator: time, and 'states' that are their times."""

    def __init__(self, fail_at=None):
        self.time, self.calls, self.fail_at = 0.0, [], fail_at

    def advance(self, dt, sample_times=None):
        self.calls.append((dt, None if sample_times is None else list(sample_times)))
        if self.fail_at is not None and self.time + dt > self.fail_at:
            raise RuntimeError("diverged")
        self.time += dt
        return None if sample_times is None else [float(t) for t in sample_times]


def _stepper(fail_at=None):
    clock, diag, out, faults = SimClock(0.005, 100.0), SimDiagnostics(), [], []
    ticks = iter(np.arange(0.0, 100.0, 0.25))       # each perf_counter() call 0.25 s later
    st = Stepper(clock, diag, lambda state, shape: out.append((clock.t_ns, state, shape)), faults.append,
                 perf_counter=lambda: float(next(ticks)))
    return st, clock, diag, out, faults, FakeSim(fail_at)


def test_stepper_publishes_at_publications_and_batches_in_order():
    st, clock, diag, out, faults, sim = _stepper()
    assert st.advance(sim, 1) and out == []          # half a period: nothing published
    assert st.advance(sim, 1) and out == [(10_000_000, None, True)]
    assert diag.stats["steps"] == 2 and diag.stats["step_wall_s"] == pytest.approx(0.5)
    batches = FreeRunBatches(10, periods=3)
    st.advance(sim, 1)                               # mid-period: the batch's first period is short
    assert st.free_run(sim, batches)
    assert sim.calls[-1][0] == pytest.approx(0.025) and sim.calls[-1][1] == pytest.approx([0.02, 0.03, 0.04])
    assert out[1:] == [(20_000_000, pytest.approx(0.02), False), (30_000_000, pytest.approx(0.03), False),
                       (40_000_000, pytest.approx(0.04), False)]
    assert clock.t_ns == round(sim.time * 1e9) == 40_000_000 and not faults
    assert not st.tick(sim, Pacer(0.005, 1.0), batches, wall=0.0) and st.tick(sim, None, batches, wall=0.0)
    assert clock.t_ns == 70_000_000                  # the pacer's first turn: none due; then a batch


def test_stepper_core_failure_is_reported_and_nothing_advances():
    st, clock, diag, out, faults, sim = _stepper(fail_at=0.012)
    assert st.advance(sim, 2)
    assert not st.advance(sim, 1) and not st.free_run(sim, FreeRunBatches(10, periods=2))
    assert clock.t_ns == 10_000_000 and len(out) == 1 and diag.stats["steps"] == 2
    assert faults == ["integration failed at t = 0.01 s: RuntimeError: diverged"] * 2


def test_build_key_follows_every_model_input_but_the_brakes():
    arm = default_model()
    key = build_key(arm, VALUES)
    assert build_key(arm.with_configuration(locked=(False, False, True)), VALUES) == key
    assert build_key(arm.with_values({"link1.length": 7.5}), VALUES) != key
    assert build_key(arm.with_configuration(theta_deg=(80.0, 0.0, 0.0)), VALUES) != key
    for name in REBUILD:
        p = next(p for p in SIM_PARAMS if p.name == name)
        other = {bool: lambda v: not v, str: lambda v: next(c for c in p.choices if c != v),
                 int: lambda v: v + 1, float: lambda v: v * 0.5 + 1e-3,
                 list: lambda v: [x * 2.0 for x in v]}[type(p.default)](p.default)
        assert build_key(arm, VALUES | {name: other}) != key, name
    assert integrator_steps(VALUES) == (None, 0.1)
    assert integrator_steps(VALUES | {"integrator.adaptive": False}) == (0.01, 0.01)
    assert integrator_steps(VALUES | {"integrator.adaptive": False, "integrator.step": 0.002}) == (0.002, 0.002)


def test_rebuilder_runs_the_factory_off_the_thread_and_reports_failures():
    gate, threads = threading.Event(), []

    def factory(arm, values):
        threads.append(threading.current_thread().name)
        gate.wait(60)
        if values["damping_ratio"] < 0:
            raise ValueError("bad damping")
        return ("sim", arm, values["damping_ratio"])
    r = Rebuilder(factory)
    try:
        assert not r.pending and not r.done()
        r.start("k1", "arm", VALUES | {"damping_ratio": 0.1})
        assert r.pending and not r.done()            # held at the gate: still building
        gate.set()
        r._future.result(60)
        assert r.done() and r.take() == (("sim", "arm", 0.1), None) and not r.pending and r.key == "k1"
        r.start("k2", "arm", VALUES | {"damping_ratio": -1.0})
        r._future.exception(60)
        assert r.take() == (None, "rebuild failed, previous model kept: ValueError: bad damping")
        assert threads and all(t.startswith("srms_sim_rebuild") for t in threads)
    finally:
        gate.set()
        r.shutdown()


def _report(d, wall, t_ns, energy, **kw):
    return d.report(wall, t_ns, energy, **({"rtf": 1.0} | kw))


def test_diagnostics_warn_when_the_energy_ledger_removed_more_than_its_threshold():
    """The core's energy ledger (integrator_energy_removed) above EXCESS_WARNING raises the
    level of an otherwise OK status; below it, or with another warning, nothing changes."""
    from srms_core.sim.energy_ledger import EXCESS_WARNING
    d = SimDiagnostics(wall=10.0)
    d.published(2.0)
    assert _report(d, 11.0, 1_000_000_000, 2.0, integrator={"energy_removed": 0.5 * EXCESS_WARNING})[:2] == \
        (OK, "running")
    level, message, values = _report(d, 12.0, 2_000_000_000, 2.0, integrator={"energy_removed": 2e-4})
    assert (level, message) == (WARN, "the integration created 0.0002 of the energy scale (removed)")
    assert values["integrator_energy_removed"] == 2e-4
    assert _report(d, 13.0, 2_000_000_000, 2.0, integrator={"energy_removed": 2e-4})[:2] == \
        (WARN, "slower than real_time_factor")


def test_diagnostics_levels_messages_and_window():
    d = SimDiagnostics(wall=10.0)
    d.published(2.0)
    d.published(5.0)                                 # the first after a (re)start is the reference
    d.stepped(100, 0.004)
    level, message, values = _report(d, 11.0, 500_000_000, 2.0)
    assert (level, message) == (WARN, "slower than real_time_factor")    # 0.5 s in 1 s at 1x
    assert values["real_time_factor_achieved"] == pytest.approx(0.5)
    assert values["step_wall_time_us"] == pytest.approx(40.0) and values["energy_drift_relative"] == 0.0
    level, message, values = _report(d, 12.0, 1_450_000_000, 2.0)
    assert (level, message) == (OK, "running") and values["real_time_factor_achieved"] == pytest.approx(0.95)
    assert values["step_wall_time_us"] == 0.0                           # counters restart per message
    assert _report(d, 13.0, 1_450_000_000, 2.0, paused=True)[:2] == (OK, "paused")
    assert _report(d, 14.0, 0, 2.0, rebuilding=True)[:2] == (WARN, "reset in progress")
    assert _report(d, 15.0, 0, 2.0, rebuild_error="rebuild failed: x")[:2] == (WARN, "rebuild failed: x")
    assert _report(d, 16.0, 0, 2.0, fault="integration failed")[:2] == (ERROR, "integration failed")
    level, message, values = _report(d, 17.0, 0, 2.01, paused=True)       # drift 5e-3, passive, undamped
    assert level == WARN and "energy drift above 0.001" in message
    assert values["energy_drift_relative"] == pytest.approx(0.005)
    assert _report(d, 18.0, 0, 2.01, paused=True, damping_ratio=0.05)[:2] == (OK, "paused")
    d.commanded()
    d.count("commands_received")
    level, _, values = _report(d, 19.0, 0, 3.0, paused=True)             # not passive: not a check
    assert level == OK and values["passive_since_reference"] is False and values["commands_received"] == 1
    d.restart()
    d.published(4.0)
    assert d.passive and d.energy_ref == 4.0
    values = _report(d, 20.0, 0, 4.0, integrator={"steps": 7}, pending_reset=True, overruns=2)[2]
    assert (values["integrator_steps"], values["pending_reset"], values["overruns"]) == (7, True, 2)
