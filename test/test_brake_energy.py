"""Brake switches create no energy (issue 19, item 3): applying a brake may remove energy
(the brake absorbs the gear train's kinetic energy), releasing one may add none (the gear
train joins at rest: srms_core.reduced.joints.gear_coupling).  Random switch sequences of
test/brake_sequences.py; the full 1000 are bench/bench_brake_energy.py (not run by CI)."""
import numpy as np
import pytest

import brake_sequences
from srms_core.sim.simulator import Simulator

#: Sequences run here: short ones (at most 1 s, at most 40 switches), about 30 s in all (142 switches)
#: on one core; bench/bench_brake_energy.py runs 1000 of 0.1-60 s.
N_SEQUENCES = 48
MAX_DURATION = 1.0


def test_random_brake_sequences_never_gain_energy_beyond_the_drive_work():
    results = [brake_sequences.run(brake_sequences.draw(seed, MAX_DURATION, 40)) for seed in range(N_SEQUENCES)]
    jump = np.array([r["switch_excess"] for r in results])
    excess = np.array([r["excess"] for r in results])
    # no switch adds energy: achieved max -1.5e-11 of the scale (every switch lost some);
    # keeping the rates at a release (the gear train's 1/2 Ig theta'^2 created): 0.99
    # (seed 12: 0.17 J grows to 31 J), and the 10 ms toggling below diverges
    worst = int(np.argmax(jump))
    assert jump.max() <= brake_sequences.TOLERANCE, (worst, results[worst])
    # the whole run: E <= E0 + W to the integration's energy error (achieved 3.55e-6, seed 9,
    # gained before its first switch: brake_sequences.RUN_TOLERANCE)
    worst = int(np.argmax(excess))
    assert excess.max() <= brake_sequences.RUN_TOLERANCE, (worst, results[worst])
    # the simulator's own energy ledger (statistics()['energy_excess'], srms_core.sim.energy_ledger)
    # equals this bookkeeping at the advances' ends (achieved within 5.8e-11, seed 22 at a
    # scale of 0.9 mJ: the ledger sums the work step by step, this per interval; dropping the
    # compiled steps' work: see the planted check in the commit)
    gap = np.array([abs(r["sim_ledger"] - r["ledger"]) for r in results])
    assert gap.max() <= 2e-10, (int(np.argmax(gap)), results[int(np.argmax(gap))])
    # the draw covers both bases, driven and undriven runs, moving starts and many switches
    assert {r["base"] for r in results} == {"fixed", "free"}
    assert any(r["W"] != 0.0 for r in results) and any(r["E0"] > 0.0 for r in results)
    assert sum(r["switches"] for r in results) >= 140


def test_brakes_toggled_every_10_ms_under_rate_commands_stay_bounded():
    """The reported case: all brakes toggled every 10 ms for 0.6 s from rest, small rate
    commands (before: 1.5e8 J, 3918 rad/s and a Newton failure at 0.39 s)."""
    sim = Simulator(brake_sequences.ARM)
    for j in range(3):
        sim.set_command(j, "velocity", 1e-3 * (j + 1))
    locked, E = True, []
    for _ in range(60):
        locked = not locked
        for j in range(3):
            sim.set_locked(j, locked)
        sim.advance(0.01)
        E.append(sim.state().energy)
    # achieved max 0.032 J (the servos' work at 1-3 mrad/s); rates: the commands and the
    # vibration of the resolved joint springs (achieved 0.0114 rad/s; 0.0076 with a fixed
    # 30 rad/s cut-off, which damps them; before the fix 3918 rad/s)
    assert max(E) < 0.1
    assert np.max(np.abs(sim.state().theta_dot)) < 0.015


def test_energy_created_by_the_integration_is_flagged():
    """A fixed-base arm with all joints released under constant efforts from rest: the
    generalised-alpha steps create energy (E - E0 - W > 0) once they outgrow the modes the
    step control leaves to the dissipation; the simulator's ledger reports it (and the
    simulation report warns above EXCESS_WARNING); under a rate servo it does not apply."""
    from srms_core.api.simulation import _energy_excess_warnings
    from srms_core.sim.energy_ledger import EXCESS_WARNING
    arm = brake_sequences.ARM.with_configuration(base="fixed", locked=(False, False, False))
    tau = np.array([12.0, -7.0, 5.0])
    sim = Simulator(arm)
    for j in range(3):
        sim.set_command(j, "effort", float(tau[j]))
    s0 = sim.state()
    E0, th0, Emax, rel = s0.energy, s0.theta, s0.energy, []
    for _ in range(40):
        sim.advance(0.1)
        s = sim.state()
        W = float(tau @ (s.theta - th0))
        Emax = max(Emax, s.energy)
        rel.append((s.energy - E0 - W) / max(E0 + abs(W), Emax))
    # achieved: 3.3e-4 of the scale (the step grows from 0.15 to 5 ms at 1.1 s), equal to
    # this recomputation within 1e-15
    x = sim.statistics()["energy_excess"]
    assert x == pytest.approx(max(rel), rel=1e-9, abs=1e-14)
    assert x > EXCESS_WARNING
    assert len(_energy_excess_warnings(sim)) == 1
    # a rate servo's work is not exact from the angles: no ledger, no figure
    servo = Simulator(arm)
    servo.set_command(0, "velocity", 1e-3)
    servo.advance(0.5)
    assert servo.statistics()["energy_excess"] is None and _energy_excess_warnings(servo) == []
