"""Brake switches create no energy (issue 19, item 3): applying a brake may remove energy
(the brake absorbs the gear train's kinetic energy), releasing one may add none (the gear
train joins at rest: srms_core.reduced.joints.gear_coupling).  Random switch sequences of
test/brake_sequences.py; the full 1000 are bench/bench_brake_energy.py (not run by CI)."""
import math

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
    # the whole run: E <= E0 + W within the 1e-9 of the scale (achieved 5.1e-13; without
    # the energy ledger's projection 3.55e-6, seed 9, gained before its first switch)
    worst = int(np.argmax(excess))
    assert excess.max() <= brake_sequences.RUN_TOLERANCE, (worst, results[worst])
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


def _released_run(base, monkeypatch=None):
    """All joints released under constant efforts from rest, 4 s read every 0.1 s: (the
    simulator, (E - E0 - W) / max(E0 + |W|, max E) per read, the momenta (P_x, P_y, H) per read)."""
    arm = brake_sequences.ARM.with_configuration(base=base, locked=(False, False, False))
    tau = np.array([12.0, -7.0, 5.0])
    sim = Simulator(arm)
    for j in range(3):
        sim.set_command(j, "effort", float(tau[j]))
    s0 = sim.state()
    E0, th0, Emax, rel, mom = s0.energy, s0.theta, s0.energy, [], []
    for _ in range(40):
        sim.advance(0.1)
        s = sim.state()
        W = float(tau @ (s.theta - th0))
        Emax = max(Emax, s.energy)
        rel.append((s.energy - E0 - W) / max(E0 + abs(W), Emax))
        mom.append(np.r_[s.linear_momentum, s.angular_momentum] if base == "free" else np.zeros(3))
    return sim, np.array(rel), np.array(mom)


@pytest.mark.parametrize("base", ["fixed", "free"])
def test_energy_created_by_the_steps_is_removed_and_reported(base, monkeypatch):
    """The generalised-alpha steps create energy once they outgrow modes that still carry
    some (the step grows from 0.15 to 5 ms at 1.1 s here); the energy ledger removes it from
    the velocities that carry no momentum, so E <= E0 + W holds, the momenta are kept, and
    the removed energy is reported (a warning above EXCESS_WARNING)."""
    from srms_core.api.simulation import _energy_excess_warnings
    from srms_core.sim import energy_ledger
    sim, rel, mom = _released_run(base)
    # achieved 1.1e-12 (fixed) / 1.5e-13 (free); removed 6.0e-4 / 8.6e-5 of the scale
    assert rel.max() <= brake_sequences.RUN_TOLERANCE
    removed = sim.statistics()["energy_removed"]
    assert removed > (energy_ledger.EXCESS_WARNING if base == "fixed" else 1e-5)
    assert len(_energy_excess_warnings(sim)) == (removed > energy_ledger.EXCESS_WARNING)
    # the free base's momenta stay at their start (0): achieved 1.3e-9 kg m/s, the integration's
    # own (the same without the projection); a Shuttle drift of 1e-4 m/s would be 10 kg m/s
    assert np.max(np.abs(mom)) <= 1e-8
    # without the projection the steps leave the excess in place (3.3e-4 / 6.5e-5 of the scale),
    # of the order of the energy removed
    monkeypatch.setattr(energy_ledger, "SLACK", math.inf)
    _, rel_free, _ = _released_run(base)
    assert 0.3 * removed < rel_free.max() < 2.0 * removed


def test_the_ledger_does_not_apply_under_a_rate_servo():
    """A rate servo's work is not exact from the angles: no ledger, no figure, no warning."""
    from srms_core.api.simulation import _energy_excess_warnings
    arm = brake_sequences.ARM.with_configuration(base="fixed", locked=(False, False, False))
    servo = Simulator(arm)
    servo.set_command(0, "velocity", 1e-3)
    servo.advance(0.5)
    stats = servo.statistics()
    assert stats["energy_excess"] is None and stats["energy_removed"] == 0.0
    assert _energy_excess_warnings(servo) == []


def test_the_projection_keeps_the_momenta_and_removes_exactly_the_excess():
    """energy_ledger.project at a free-base state with random rates (momenta not zero): the
    Shuttle rows M[0:3, :] q' (the momenta) are unchanged and the kinetic energy drops by
    the excess asked for; on the fixed base the rates scale."""
    from srms_core.sim import energy_ledger
    rng = np.random.default_rng(3)
    for base in ("free", "fixed"):
        sim = Simulator(brake_sequences.ARM.with_configuration(base=base, locked=(False, True, False)))
        eq = sim.current.eq
        q = sim.current.q + 1e-3 * rng.standard_normal(len(sim.current.q))
        v = rng.standard_normal(len(q))
        M = eq.m.mass_matrix(q)
        T = 0.5 * v @ M @ v
        for x in (1e-9 * T, 0.05 * T):
            v2, removed = energy_ledger.project(eq, q, v, M, x)
            # achieved: momenta within 1.7e-16 of their largest, the removed energy within 8e-8 of
            # x = 1e-9 T (the square root's cancellation) and 4e-15 of x = 0.05 T; planted: the
            # free base's d = q' (no Shuttle part) changes the momenta by 5e-10 of theirs
            assert removed == pytest.approx(x, rel=1e-6)
            assert T - 0.5 * v2 @ M @ v2 == pytest.approx(x, rel=1e-6, abs=1e-13 * T)
            if base == "free":
                p, p2 = M[:3] @ v, M[:3] @ v2
                assert np.max(np.abs(p2 - p)) <= 1e-12 * np.max(np.abs(p))
            else:
                assert np.allclose(v2 / v, v2[0] / v[0], rtol=1e-12, atol=0.0)
