"""Energy ledger of a run: E - E0 - W, the energy the integration created (issue 19, item 3).

Lagrange's equations (Eq. 27) conserve E - W exactly, E = T + V the energy and W the work
of the joint torques; modal damping and the damping of the modes above the cut-off only
remove energy, and a brake switch never adds any (:mod:`srms_core.reduced.joints`).  The
generalised-alpha method does not conserve it: with a configuration-dependent M(q) it
has no energy bound, and its energy error at the error-controlled steps is about the
tolerance (docs/simulator-notes.md: a released arm under constant efforts from rest ends
4 s with E - E0 - W = +2e-4 of the work).  The ledger measures it, so that a run that
created energy says so (``Simulator.statistics()['energy_excess']`` and a warning in the
simulation report); it does not change the steps.

The ledger holds the energy E_ref at its start (its *anchor*), the work W of the drives
since and the largest energy at a check.  At the end of every ``advance`` the excess
E - E_ref - W is checked against the scale max(E_ref + |W|, max E).  The ledger runs across
brake switches and restarts where the state is set from outside (an excited mode, a
static load, modal values, a reset).  It applies where the work is exact from the joint
angles: every unlocked joint's drive is 'none' or an effort constant over the interval
between the profiles' breaks (W += tau_j delta theta_j), with error-controlled steps.
Servo drives and time-varying efforts (whose work would need a quadrature of
tau theta' with its own error) and fixed steps suspend it; it restarts after them.
"""
from __future__ import annotations

import numpy as np

__all__ = ["guarded", "new_ledger", "energy", "add_work", "check", "EXCESS_WARNING"]

#: An excess above this fraction of the scale is reported as a warning: the integration's
#: energy error at the default rtol 1e-6 stays below it in free vibration and driven starts
#: (test/brake_sequences.py: 1.25e-6 at most in seeds 9 and 81, 5 of 1000 above it).
EXCESS_WARNING = 5e-6
#: the ledger's entries (a float array)
E_REF, WORK, E_MAX = range(3)


def guarded(drives, unlocked, t0: float, t1: float) -> bool:
    """True when the drives' work over (t0, t1) [s] is exact from the joint angles: each
    unlocked joint's drive is 'none' or an effort whose setpoint is constant there
    (compiled terms all constant pieces: :meth:`srms_core.reduced.profiles.Profile.terms`)."""
    for j in range(3):
        if not unlocked[j] or drives.mode[j] == "none":
            continue
        if drives.mode[j] != "effort":
            return False
        terms = drives.profile[j].terms(t0, t1)
        if terms is None or any(int(kind) != 0 for _, _, kind, _ in terms):
            return False
    return True


def new_ledger(E: float) -> np.ndarray:
    """A ledger anchored at the energy ``E`` [J]: [E_ref, W, max E]."""
    return np.array([E, 0.0, E])


def energy(eq, q, v) -> float:
    """E = 1/2 q'^T M(q) q' + 1/2 (q - q_held)^T K (q - q_held) [J] of the equations ``eq``
    (SimState.energy to rounding)."""
    m = eq.m
    d = q - eq.q_held
    return float(0.5 * v @ (m.mass_matrix(q) @ v) + 0.5 * d @ (m.K @ d))


def add_work(ledger, drives, unlocked, t: float, theta0, theta1) -> None:
    """The work [J] of the constant efforts, at their value at ``t`` [s] (inside the
    interval), on the unlocked joints from the angles ``theta0`` to ``theta1`` (3,) [rad],
    into the ledger."""
    for j in range(3):
        if unlocked[j] and drives.mode[j] == "effort":
            ledger[WORK] += float(drives.profile[j](t)) * float(theta1[j] - theta0[j])


def check(ledger, E: float) -> float:
    """The excess (E - E_ref - W) / max(E_ref + |W|, max E) at the energy ``E`` [J]
    (0 when the scale is 0: a run at rest); updates the ledger's largest energy."""
    ledger[E_MAX] = max(ledger[E_MAX], E)
    scale = max(ledger[E_REF] + abs(ledger[WORK]), ledger[E_MAX])
    excess = E - ledger[E_REF] - ledger[WORK]
    return excess / scale if scale > 0.0 else 0.0
