"""Energy ledger of a run: no step leaves more energy than the start plus the drives'
work (issue 19, item 3).

Lagrange's equations (Eq. 27) conserve E - W exactly, E = T + V the energy and W the work
of the joint torques; modal damping and the damping of the modes above the cut-off only
remove energy, and a brake switch never adds any (:mod:`srms_core.reduced.joints`).  The
generalised-alpha method does not conserve it: with a configuration-dependent M(q) it has
no energy bound, and its energy error at the error-controlled steps is about the tolerance
(docs/simulator-notes.md: a released arm under constant efforts from rest ends 4 s with
E - E0 - W = +2e-4 of the work, once its steps outgrow modes that still carry energy).

The ledger holds the energy E_ref at its start (its *anchor*), the work W of the drives
since, the largest energy and the energy removed.  After every step, an energy above
E_ref + W (by more than :data:`SLACK` of the scale max(E_ref + |W|, max E)) is removed
from the velocities (:func:`removal`): q' -> q' - lam d, d the part of q' that carries no
momentum (on the fixed base q' itself; on the free base q' less the Shuttle velocity
that carries the arm's momenta, so the momenta are kept), lam such that the kinetic
energy drops by the excess.  It is a projection onto the energy bound (Hairer, Lubich
and Wanner, Geometric Numerical Integration, IV.4) that acts only on energy the steps
created; the amount removed is reported (``Simulator.statistics()['energy_removed']``,
relative to the scale, and a warning in the simulation report above
:data:`EXCESS_WARNING`), so that a model or step that creates energy is not hidden.
:meth:`srms_core.sim.stepping.Stepper.bound_energy` does it in the Python loop,
:func:`energy_step_kernel` (numba, with the force kernel's mass matrix) in the compiled one.

The ledger runs across brake switches and restarts where the state is set from outside
(an excited mode, a static load, modal values, a reset).  It applies where the work is
exact from the joint angles: every unlocked joint's drive is 'none' or an effort constant
over the interval between the profiles' breaks (dW = tau_j delta theta_j).  Servo drives
and time-varying efforts (whose work would need a quadrature of tau theta' with its own
error) suspend it; it restarts after them.
"""
from __future__ import annotations

import math

import numpy as np

from . import fast_step
from ..reduced import force_kernel

__all__ = ["guarded", "new_ledger", "energy", "step_work", "removal", "project", "excess", "record",
           "energy_step_kernel", "record_kernel", "SLACK", "EXCESS_WARNING"]

#: Energy above E_ref + W, as a fraction of the scale, that is left in place (rounding).
SLACK = 1e-12
#: A removed energy (or an excess) above this fraction of the scale is reported as a
#: warning.  The projection changes the rates by about half the removed fraction, so below it
#: the change is far inside the simulator's accuracy (0.5 % smooth, 3 % step slews); the
#: default free-base 100 N m bang-bang elbow slew removes 6.2e-6; of the 1000 brake sequences of
#: bench/bench_brake_energy.py 156 remove some, 3 more than this (1.9e-4 at most); a
#: constraint-shape start without high-mode damping 1.8e-2.
EXCESS_WARNING = 1e-4
#: the ledger's entries (a float array, shared by the Python and the compiled loop)
E_REF, WORK, E_MAX, REMOVED = range(4)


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
    """A ledger anchored at the energy ``E`` [J]: [E_ref, W, max E, removed]."""
    return np.array([E, 0.0, E, 0.0])


def energy(eq, q, v, M=None) -> float:
    """E = 1/2 q'^T M(q) q' + V [J] of the equations ``eq``, V the model's
    :meth:`~srms_core.reduced.tangent_model.ReducedModel.potential_energy` about the held
    angles (SimState.energy; ``M`` = M(q) if at hand).  The compiled loop's
    :func:`_energy_step` computes V as 1/2 (q - q_held)^T K (q - q_held), equal to rounding."""
    m = eq.m
    M = m.mass_matrix(q) if M is None else M
    return float(0.5 * v @ (M @ v)) + m.potential_energy(q, eq.q_held[m.layout.theta])


def step_work(drives, unlocked, th, t: float, q0, q1) -> float:
    """Work [J] of the constant efforts, at their value at ``t`` [s] (inside the step), on
    the unlocked joints over a step from q0 to q1 (``th`` the joint angles' indices in q)."""
    w = 0.0
    for j in range(3):
        if unlocked[j] and drives.mode[j] == "effort":
            w += float(drives.profile[j](t)) * float(q1[th[j]] - q0[th[j]])
    return w


def excess(ledger, E: float, dW: float) -> tuple[float, float]:
    """(E - E_ref - W - dW [J], the scale max(E_ref + |W + dW|, max E, E) [J])."""
    W = ledger[WORK] + dW
    return E - ledger[E_REF] - W, max(ledger[E_REF] + abs(W), ledger[E_MAX], E)


def removal(a: float, x: float) -> tuple[float, float]:
    """(lam, removed [J]): the kinetic energy of q' - lam d is T - removed, with a =
    d^T M d (= q'^T M d) and the excess x [J]: (1 - lam)^2 a / 2 = a / 2 - x, all of a / 2
    when x exceeds it."""
    if not a > 0.0 or not x > 0.0:
        return 0.0, 0.0
    r = 1.0 - 2.0 * x / a
    lam = 1.0 - math.sqrt(r) if r > 0.0 else 1.0
    return lam, 0.5 * a * (1.0 - (1.0 - lam) ** 2)


def project(eq, q, v, M, x: float):
    """(q' - lam d (nq,), removed [J]) for the excess x [J] (:func:`removal`); M = M(q)."""
    d = v.copy()
    if eq.momentum_rows:                     # the Shuttle velocity that carries the arm's momenta
        d[:3] = -np.linalg.solve(M[:3, :3], M[:3, 3:] @ v[3:])
    lam, removed = removal(float(d @ (M @ d)), x)
    return v - lam * d, removed


def record(ledger, E1: float, dW: float, removed: float) -> None:
    """A step into the ledger (in place): its work, end energy and removed energy [J]."""
    ledger[WORK] += dW
    ledger[E_MAX] = max(ledger[E_MAX], E1)
    ledger[REMOVED] += removed


def _energy_step(q0, q1, v1, setp, drive, inertia, springs, free, ledger, slack, d):
    """Stepper.bound_energy for the compiled loop, without its effect: (dW, E1, lam, removed)
    of a step from q0 to (q1, v1), the removal's direction in ``d`` (n,); the loop applies
    q'1 - lam d and records the step once the step is accepted.  M is the force kernel's at
    the Newton iteration's last residual (:func:`srms_core.reduced.force_kernel.mass_product`:
    one correction before (q1, v1), so E1 is that of (q1, v1) to about 1e-14 of itself); the
    free base's M_ss^-1 M_sa q'_a by Cholesky."""
    th, unlocked, modes = drive[0], drive[1], drive[2]
    short, work, F, Mb, y = inertia[0], inertia[4], inertia[5], inertia[6], inertia[7]
    K, qh = springs[0], springs[1]
    n = q1.shape[0]
    dW = 0.0
    for j in range(3):
        if unlocked[j] and modes[j] == 1:
            dW += setp[j] * (q1[th[j]] - q0[th[j]])
    force_kernel.mass_product(v1, short, work, F)
    E1 = 0.0
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += K[i, j] * (q1[j] - qh[j])
        E1 += 0.5 * (v1[i] * F[i] + (q1[i] - qh[i]) * acc)
    x, scale = _excess(ledger, E1, dW)
    lam = removed = 0.0
    if x > slack * scale:
        for i in range(n):
            d[i] = v1[i]
        if free:                           # the Shuttle velocity that carries the arm's momenta
            r0 = r1 = r2 = 0.0
            for j in range(3, n):
                r0 += Mb[0, j] * v1[j]
                r1 += Mb[1, j] * v1[j]
                r2 += Mb[2, j] * v1[j]
            fast_step._solve3(Mb, r0, r1, r2, y)
            d[0], d[1], d[2] = -y[0], -y[1], -y[2]
            force_kernel.mass_product(d, short, work, F)
        a = 0.0
        for i in range(n):
            a += d[i] * F[i]
        lam, removed = _removal(a, x)
    return dW, E1, lam, removed


_excess, _removal = excess, removal
record_kernel = record
if fast_step.AVAILABLE:  # pragma: no branch
    import numba
    _excess = numba.njit(cache=True)(excess)
    _removal = numba.njit(cache=True)(removal)
    record_kernel = numba.njit(cache=True)(record)
    energy_step_kernel = numba.njit(cache=True)(_energy_step)
else:
    energy_step_kernel = None
