"""Random brake-switch sequences and their energy balance (issue 19, item 3), shared by
test/test_brake_energy.py (a few short sequences) and bench/bench_brake_energy.py (1000).

A sequence, drawn from a seed: a base (fixed / free), a start (at rest, or vibrating in
a mode of the linearised model), a duration of 0.1-60 s, switch times 1 ms to 1 s apart
(log-uniform), each switch toggling a random non-empty subset of the three brakes, and
optionally small constant drive torques ('effort', 1-20 N m on each joint; they act while
the joint is unlocked).  The work of a constant torque is exact: tau_j times the change
of theta_j over each interval in which joint j is unlocked.

Physics: applying a brake may remove energy (the brake absorbs the gear train's kinetic
energy), releasing one may add none (the gear train joins at rest, the locked spring's
energy leaves), and the simulator removes the energy its steps create above E0 + W
(srms_core.sim.energy_ledger), so at every switch and every interval end E <= E0 + W;
``run`` returns the largest excess of E over E0 + W and the largest gain across a switch,
divided by the scale max(E0 + sum |W_j|, max E) (the energies that were in play), and the
energy the simulator removed (``removed``, relative to its own scale).
"""
from __future__ import annotations

import math

import numpy as np

import srms_core
from srms_core.sim.simulator import Simulator

ARM = srms_core.default_model()
#: Largest accepted energy gain across a switch itself, relative to the scale (the issue's bound).
TOLERANCE = 1e-9
#: Largest accepted excess of E over E0 + W over a whole run, relative to the scale: the
#: issue's bound.  Without the energy ledger's projection the integration's own energy error
#: exceeds it (seed 9 gains 3.55e-6 before any switch, driven by effort steps while it
#: vibrates; 5 of the 1000 sequences of bench/bench_brake_energy.py 2.2e-5 to 1.6e-4).
RUN_TOLERANCE = 1e-9


def draw(seed, max_duration=60.0, max_switches=None):
    """The sequence of ``seed``: dict(base, amplitude, mode, torques, times, masks)."""
    rng = np.random.default_rng(seed)
    base = ("fixed", "free")[int(rng.integers(2))]
    duration = math.exp(rng.uniform(math.log(0.1), math.log(max_duration)))
    times, t = [], 0.0
    while True:
        t += math.exp(rng.uniform(math.log(1e-3), math.log(1.0)))
        if t >= duration or (max_switches is not None and len(times) >= max_switches):
            break
        times.append(t)
    masks = [rng.integers(1, 8) for _ in times]                     # non-empty subsets of the 3 brakes
    masks = [np.array([(m >> j) & 1 for j in range(3)], dtype=bool) for m in masks]
    start = int(rng.integers(3))           # 0 at rest, 1-2 vibrating in the lowest modes
    amplitude = 0.0 if start == 0 else math.exp(rng.uniform(math.log(1e-3), math.log(1.0)))
    driven = bool(rng.integers(2))
    torques = rng.uniform(1.0, 20.0, 3) * rng.choice([-1.0, 1.0], 3) if driven else np.zeros(3)
    locked0 = rng.integers(0, 2, 3).astype(bool)
    return {"base": base, "duration": duration, "times": times, "masks": masks, "locked0": locked0,
            "mode": start - 1, "amplitude": amplitude, "torques": torques}


def run(seq, rtol=None):
    """Simulate ``seq`` (:func:`draw`) with the simulator's defaults (``rtol`` None) or
    tolerance ``rtol``; returns dict(excess, switch_excess, scale, E0, W, E, switches, ...)
    with excess the largest (E - E0 - W) / scale over the switch instants (before and
    after each switch) and the end, and switch_excess the largest energy change across
    a switch itself over the scale."""
    arm = ARM.with_configuration(base=seq["base"], locked=tuple(bool(b) for b in seq["locked0"]))
    sim = Simulator(arm, rtol=rtol)
    if seq["amplitude"] > 0.0:
        sim.excite_mode(seq["amplitude"], seq["mode"])
    tau = seq["torques"]
    for j in range(3):
        if tau[j] != 0.0:
            sim.set_command(j, "effort", float(tau[j]))
    st = sim.state()
    E0, W, absW = st.energy, 0.0, 0.0
    Emax = E0
    checks, jumps = [], [-math.inf]

    def interval(t_next):
        nonlocal W, absW
        th0, unl = sim.state().theta, ~np.asarray(sim.locked)
        sim.advance(t_next - sim.time)
        w = np.where(unl, tau * (sim.state().theta - th0), 0.0)
        W += float(w.sum())
        absW += float(np.abs(w).sum())

    for t, mask in zip(seq["times"], seq["masks"]):
        interval(t)
        Ea = sim.state().energy
        checks.append(Ea - E0 - W)
        for j in np.flatnonzero(mask):
            sim.set_locked(int(j), not sim.locked[j])
        checks.append(sim.state().energy - E0 - W)
        jumps.append(sim.state().energy - Ea)
        Emax = max(Emax, sim.state().energy)
    interval(seq["duration"])
    E = sim.state().energy
    checks.append(E - E0 - W)
    Emax = max(Emax, E)
    scale = max(E0 + absW, Emax)
    def rel(x):
        return x / scale if scale > 0 else (0.0 if x <= 0 else math.inf)

    stats = sim.statistics()
    return {"excess": rel(max(checks)), "switch_excess": rel(max(jumps)), "scale": scale, "E0": E0, "W": W, "E": E,
            "switches": len(seq["times"]), "steps": stats["steps"], "base": seq["base"],
            "removed": stats["energy_removed"]}
