"""Compiled step loop (optional: numba): many error-controlled generalised-alpha steps
of :class:`srms_core.sim.stepping.Stepper` in one compiled call.

:meth:`Stepper.advance_alpha <srms_core.sim.stepping.Stepper.advance_alpha>` hands the
plain steps of an interval without input breaks to :func:`run_steps`: those that end
before the interval's end, with the stored Jacobian (the chord iteration of
:func:`srms_core.sim.fast_step.newton_kernel`; a new step size refactors the Newton
matrix here) and error modes that still hold.  Each step repeats the Python loop's
arithmetic: the drives' setpoints from the profiles' terms
(:meth:`srms_core.reduced.profiles.Profile.terms`, shaped commands included), the Newton
iteration, the error norm (:func:`srms_core.sim.fast_step.error_ratio`), the step-size
control with its hysteresis, rejections, the energy ledger's projection
(:mod:`srms_core.sim.energy_ledger`), and the samples: interpolated (the free base's
with the Shuttle velocity of the conserved momenta) or, a lone sample, by the side step
from the step start.  Everything else returns to the Python loop: the last step of an
interval, a Newton iteration (or side step) that wants a fresh Jacobian or fails, joint
angles that moved the error modes, and every :attr:`CompiledLoop.MAX_STEPS` steps.  The
Python loop then takes that step as before, so the two paths differ only in rounding
(the Newton matrix's factors, the projection's solve); ``test/test_compiled_loop.py``
compares them.  The LU factorisation is written out (:func:`_lu_factor`): numba has no
LAPACK getrf that returns the factors.
"""
from __future__ import annotations

import math

import numpy as np

from . import energy_ledger, fast_step
from ..reduced import force_kernel
from ..reduced.joints import SATURATION_KNEE
from .readout import CUBIC, QUINTIC

__all__ = ["AVAILABLE", "CompiledLoop", "run_steps", "pieces", "compiled_setpoint", "STOP_REASONS"]

AVAILABLE = fast_step.AVAILABLE
#: why :func:`run_steps` returned (its first result)
STOP_REASONS = ("steps", "end", "sample", "newton", "jacobian", "modes", "singular", "tiny")


def _lu_factor(S, LU, piv):
    """LU factors of S with partial pivoting into LU and piv (LAPACK getrf's layout, 0-based
    row interchanges); False if S is singular."""
    n = S.shape[0]
    for i in range(n):
        for j in range(n):
            LU[i, j] = S[i, j]
    for k in range(n):
        p = k
        big = abs(LU[k, k])
        for i in range(k + 1, n):
            if abs(LU[i, k]) > big:
                big = abs(LU[i, k])
                p = i
        piv[k] = p
        if big == 0.0:
            return False
        if p != k:
            for j in range(n):
                tmp = LU[k, j]
                LU[k, j] = LU[p, j]
                LU[p, j] = tmp
        for i in range(k + 1, n):
            LU[i, k] /= LU[k, k]
            m = LU[i, k]
            for j in range(k + 1, n):
                LU[i, j] -= m * LU[k, j]
    return True


def _value(pc, j, t):
    """Drive j's setpoint at t from its terms ``pc`` = (n (3,), amplitude, shift, kind (3, T),
    c (3, T, 4)): sum_i A_i piece_i(t - s_i) in the order of ShapedProfile.__call__."""
    nterm, amp, shift, kind, c = pc
    v = 0.0
    for i in range(nterm[j]):
        v += amp[j, i] * _setpoint(kind[j, i], c[j, i], t - shift[j, i])
    return v


def _setpoint(kind, c, t):
    """A profile's value at t from its piece (kind, c): Profile.piece's forms."""
    if kind == 0:
        return c[0]
    if kind == 1:
        s = (t - c[0]) / (c[1] - c[0])
        return c[2] + s * (c[3] - c[2])
    v = 0.5 * c[1] * (1.0 - math.cos(2.0 * math.pi * (t - c[0]) / c[2]))
    return v if c[3] > 0.0 else -v


def _factor(jac, coef, h, S, LU, piv):
    """GeneralizedAlpha.newton_matrix with the stored Jacobian jac = (Kq, Cq, Mq) for the
    step h [s], factored into LU, piv; False if singular."""
    Kq, Cq, Mq = jac
    am, af, bet, gam = coef
    n = S.shape[0]
    for j in range(n):
        kj = (1.0 - af[j]) / (1.0 - am[j])
        c1 = gam[j] * kj * h
        c2 = bet[j] * kj * h * h
        for i in range(n):
            S[i, j] = Mq[i, j] + Cq[i, j] * c1 + Kq[i, j] * c2
    return _lu_factor(S, LU, piv)


def _interpolate(state, out, t0, hh, te, k, k1, P, cubic, Qs, Vs):
    """The samples te[k:k1] of the step of hh [s] from t0 (start ``state``, end ``out``) into
    Qs, Vs: Stepper.advance_alpha's quintic Hermite interpolant with the kept modes'
    accelerations P q''."""
    n = state.shape[1]
    a0p = np.empty(n)
    a1p = np.empty(n)
    for i in range(n):
        s0 = 0.0
        s1 = 0.0
        for j in range(n):
            s0 += P[i, j] * state[2, j]
            s1 += P[i, j] * out[2, j]
        a0p[i] = s0
        a1p[i] = s1
    ss = np.empty(k1 - k)
    for i in range(k1 - k):
        ss[i] = min(max((te[k + i] - t0) / hh, 0.0), 1.0)
    fast_step.hermite_kernel(state[0], state[1], a0p, out[0], out[1], a1p, hh, ss, cubic, QUINTIC, CUBIC,
                             Qs[k:k1], Vs[k:k1])


def _project(q, qd, inertia, p0, zero, out):
    """Equations.project: q' (into ``out``) with the Shuttle's velocity corrected so that the
    momenta C(q) q' equal p0, C = charge_rows(M(q)) (M's Shuttle rows from the force
    kernel; ``zero`` a zero vector (n,) for its rates and accelerations)."""
    short, shortening, expansion, layout, work, F, Mb, y = inertia
    if short:
        force_kernel.force_shortened(q, zero, zero, True, shortening, expansion, layout, work, F, Mb)
    else:
        force_kernel.force_kernel(q, zero, zero, True, expansion, layout, work, F, Mb)
    n = q.shape[0]
    C = np.empty((3, n))
    for j in range(n):
        C[0, j] = Mb[0, j]
        C[1, j] = Mb[1, j]
        C[2, j] = Mb[2, j] + q[0] * Mb[1, j] - q[1] * Mb[0, j]
    r = np.empty(3)
    for i in range(3):
        acc = 0.0
        for j in range(n):
            acc += C[i, j] * qd[j]
        r[i] = p0[i] - acc
    dv = np.linalg.solve(C[:, :3].copy(), r)
    for j in range(n):
        out[j] = qd[j]
    for i in range(3):
        out[i] += dv[i]


def _run(state, t, h, stop, hmax, max_steps, coef, jac, lu, ctl, err, inertia, springs, drive, base, pc, samples,
         bound):
    """Steps from (t, state) with step size h [s] until a reason to return (STOP_REASONS).

    state (4, n): q, q', q'', a, updated in place with each accepted step.  jac = (Kq, Cq,
    Mq) the stored Jacobian; lu = (LU, piv, lu_h (1,)) the Newton matrix's factors for
    the step lu_h[0], refactored here on a new step; ctl = (tol, roundoff, max_it, min_it,
    refresh, check_every, theta, checked) with theta, checked the integrator's convergence
    rate and steps since it was measured; err = (w, B, nf, nr, q_ref, atol, rtol, floor,
    resolve_frac, resolve_max, error_coefficient, th, theta_modes, move); drive = (th,
    unlocked, modes, kv, kp, kd, lim, knee); pc the profiles' terms (:func:`pieces`);
    samples = (te, k (1,), Qs, Vs, P, cubic, free): the sample times te (m,) from index k[0]
    on, whose states go into Qs, Vs (m, n): a lone sample (sparser than the steps) by
    Stepper.side_step's step from the step start, the others by the Hermite interpolant of
    the Python loop (accelerations P q'', the ``cubic`` mask; ``free``: the free base,
    whose samples inside a step get the Shuttle velocity of the conserved momenta);
    bound = (on, ledger (4,), slack): the energy ledger (:mod:`srms_core.sim.energy_ledger`),
    applied to each accepted step when ``on``.

    Returns (reason, t, h, theta, checked, accepted, rejected, iterations, residuals)."""
    tol, roundoff, max_it, min_it, refresh, check_every, theta, checked = ctl
    w, B, nf, nr, q_ref, atol, rtol, floor, resolve_frac, resolve_max, errc, th, theta_modes, move = err
    dth, unlocked, modes, kv, kp, kd, lim, knee = drive
    LU, piv, lu_h = lu
    te, kk, Qs, Vs, P, cubic, free = samples
    bound_on, ledger, slack = bound
    nte = te.shape[0]
    n = state.shape[1]
    out = np.empty((4, n))
    side = np.empty((4, n))
    S = np.empty((n, n))
    LU2 = np.empty((n, n))
    piv2 = np.empty(n, dtype=np.int64)
    e = np.empty(n)
    setp = np.empty(3)
    zero = np.zeros(n)
    d_scratch = np.zeros(n)
    dW = E1 = lam = removed = 0.0
    accepted = rejected = iterations = residuals = 0
    while True:
        if accepted >= max_steps:
            return 0, t, h, theta, checked, accepted, rejected, iterations, residuals
        hh = min(h, stop - t)
        if hh >= stop - t or stop - t - hh < 1e-9 * hh:
            return 1, t, h, theta, checked, accepted, rejected, iterations, residuals
        t_eval = t + hh
        k = kk[0]
        lone = False
        if k < nte and te[k] <= t_eval + 1e-9 * max(1.0, t_eval):       # a sample in this step
            lone = t + 1e-9 < te[k] < t_eval - 1e-9 * hh and \
                (k + 1 >= nte or te[k + 1] > t_eval + 1e-12 * max(1.0, t_eval))
        if hh <= 1e-8 * max(1.0, t_eval):   # near the interval's ends: the Python loop's jump test
            return 7, t, h, theta, checked, accepted, rejected, iterations, residuals
        if lu_h[0] != hh:
            if not _factor(jac, coef, hh, S, LU, piv):
                lu_h[0] = -1.0
                return 6, t, h, theta, checked, accepted, rejected, iterations, residuals
            lu_h[0] = hh
        for j in range(3):
            setp[j] = _value(pc, j, t_eval)
        d = (dth, unlocked, modes, setp, kv, kp, kd, lim, knee)
        control = (tol, roundoff, max_it, min_it, theta, checked < check_every, refresh)
        it, status, theta1, measured = fast_step.newton_kernel(state[0], state[1], state[2], state[3], hh, coef,
                                                               (LU, piv), control, inertia, springs, d, base, out)
        if status != 0:                    # the Python loop redoes this step (a fresh Jacobian)
            return 3, t, h, theta, checked, accepted, rejected, iterations, residuals
        moved = 0.0
        for j in range(3):
            moved = max(moved, abs(out[0, th[j]] - theta_modes[j]))
        if moved > move:                   # new error modes: the Python loop redoes this step
            return 5, t, h, theta, checked, accepted, rejected, iterations, residuals
        theta0, checked0 = theta, checked              # before this step (it may be handed back)
        if measured:
            checked = 0
        theta = theta1
        checked += 1
        fresh = theta > refresh and it >= 2            # a slow chord: a fresh Jacobian next step
        c = errc * hh * hh
        for i in range(n):
            e[i] = c * (out[2, i] - state[2, i])
        r = fast_step.error_ratio(w, B, nf, nr, out[0], q_ref, out[1], e, atol, rtol, floor, resolve_frac,
                                  resolve_max)
        fac = 0.9 * r ** (-1.0 / 3.0) if r > 0 else 2.0
        if not r <= 1.0:
            if hh <= 1e-9:
                return 7, t, h, theta0, checked0, accepted, rejected, iterations, residuals
            residuals += it
            h = hh * max(0.2, fac) if math.isfinite(fac) else 0.25 * hh
            rejected += 1
            if fresh:
                return 4, t, h, theta, checked, accepted, rejected, iterations, residuals
            continue
        if bound_on:                       # the energy ledger, before the side step reuses the kernel
            dW, E1, lam, removed = energy_ledger.energy_step_kernel(state[0], out[0], out[1], setp, d, inertia,
                                                                    springs, free, ledger, slack, d_scratch)
        if lone:                           # Stepper.side_step: from the step start to the sample
            hs = te[k] - t
            if fresh or not _factor(jac, coef, hs, S, LU2, piv2):
                return 2, t, h, theta0, checked0, accepted, rejected, iterations, residuals
            for j in range(3):
                setp[j] = _value(pc, j, te[k])
            control = (tol, roundoff, max_it, min_it, theta, checked < check_every, refresh)
            it2, status, _, _ = fast_step.newton_kernel(state[0], state[1], state[2], state[3], hs, coef,
                                                        (LU2, piv2), control, inertia, springs, d, base, side)
            if status != 0:                # the Python loop's side step refreshes the Jacobian
                return 2, t, h, theta0, checked0, accepted, rejected, iterations, residuals
            residuals += it2
            for i in range(n):
                Qs[k, i] = side[0, i]
                Vs[k, i] = side[1, i]
        if bound_on:                       # the step is accepted: its energy removed, recorded
            if lam > 0.0:
                for i in range(n):
                    out[1, i] -= lam * d_scratch[i]
            energy_ledger.record_kernel(ledger, E1 - removed, dW, removed)
        residuals += it
        cand = min(hmax, hh * min(2.0, max(0.3, fac)))
        if not 0.9 <= fac <= 1.25:         # hysteresis: keep h and the Newton matrix
            h = cand
        t0 = t
        t = t_eval if stop - t_eval > 1e-12 else stop
        k1 = k
        while k1 < nte and te[k1] <= t + 1e-12 * max(1.0, t):
            k1 += 1
        kl = k + 1 if lone else k          # the interpolated ones (on the free base: at s = 1)
        if k1 > kl:
            _interpolate(state, out, t0, hh, te, kl, k1, P, cubic, Qs, Vs)
            for i in range(kl, k1):        # the free base: inside the step, the momenta restored
                if free and 0.0 < (te[i] - t0) / hh < 1.0:
                    _project(Qs[i], Vs[i].copy(), inertia, base[1], zero, Vs[i])
        kk[0] = max(k1, kl)
        for m in range(4):
            for i in range(n):
                state[m, i] = out[m, i]
        accepted += 1
        iterations += it
        if fresh:
            return 4, t, h, theta, checked, accepted, rejected, iterations, residuals


if AVAILABLE:  # pragma: no branch
    import numba
    _lu_factor = numba.njit(cache=True)(_lu_factor)
    _setpoint = numba.njit(cache=True)(_setpoint)
    _value = numba.njit(cache=True)(_value)
    _factor = numba.njit(cache=True)(_factor)
    _interpolate = numba.njit(cache=True)(_interpolate)
    _project = numba.njit(cache=True)(_project)
    run_steps = numba.njit(cache=True)(_run)
else:
    run_steps = None
#: a drive's setpoint from its compiled terms, as the loop evaluates it (test/test_compiled_loop.py)
compiled_setpoint = _value


def pieces(profiles, t0, t1):
    """The three drives' profiles on (t0, t1) as the arrays of their terms
    (:meth:`Profile.terms <srms_core.reduced.profiles.Profile.terms>`): (n (3,), amplitude,
    shift, kind (3, T), c (3, T, 4)); None when one has no compiled form."""
    terms = [p.terms(t0, t1) for p in profiles]
    if any(x is None for x in terms):
        return None
    T = max(len(x) for x in terms)
    n = np.array([len(x) for x in terms], dtype=np.int64)
    amp, shift, kind, c = np.zeros((3, T)), np.zeros((3, T)), np.zeros((3, T), dtype=np.int64), np.zeros((3, T, 4))
    for j, x in enumerate(terms):
        for i, (a, s, k, ci) in enumerate(x):
            amp[j, i], shift[j, i], kind[j, i], c[j, i] = a, s, k, ci
    return n, amp, shift, kind, c


class CompiledLoop:
    """:func:`run_steps` for a :class:`srms_core.sim.stepping.Stepper`: builds its arguments
    from the simulator's state, integrator and settings, and writes the results back."""

    #: accepted steps per compiled call at most: the Python loop (Ctrl-C, progress) runs between
    MAX_STEPS = 2000

    def __init__(self, st, drives, integrator, settings, error_constants):
        self.st, self.drives, self.ga, self.settings = st, drives, integrator, settings
        self.floor, self.resolve_frac, self.resolve_factor, self.move = error_constants
        #: why the compiled calls returned (counts) and the steps they took
        self.reasons = dict.fromkeys(STOP_REASONS, 0)
        self.accepted = 0

    def run(self, h: float, stop: float, samples, ledger=None) -> float:
        """Advance the state by plain steps of the interval that ends at ``stop`` [s];
        ``samples`` = (te, k (1,), Qs, Vs, servo) of :meth:`Stepper.advance_alpha
        <srms_core.sim.stepping.Stepper.advance_alpha>` (sample times, the next one's index,
        the buffers of their states, the cubic mask); ``ledger`` the energy ledger
        (:mod:`srms_core.sim.energy_ledger`; None: it does not apply), updated in place;
        returns the step size to go on with [s]."""
        st, ga, cfg = self.st, self.ga, self.settings
        comp = st.eq.compiled
        jac, lu, theta, checked = ga.chord()
        if comp is None or jac is None:
            return h
        te, k, Qs, Vs, servo = samples
        free = bool(st.eq.momentum_rows)
        if st.time + h >= stop:
            return h                                   # the next step is the Python loop's
        pc = pieces(self.drives.profile, st.time, stop)
        if pc is None:
            return h
        n = len(st.q)
        state = np.array([st.q, st.v, st.qdd, st.a])
        if lu is not None:
            (LU, piv), lu_h = lu
            LU, piv, lu_h = LU.copy(), piv.copy(), np.array([lu_h])
        else:
            LU, piv, lu_h = np.zeros((n, n)), np.zeros(n, dtype=np.int64), np.array([-1.0])
        jac = tuple(np.ascontiguousarray(x, dtype=float) for x in jac)
        eq = st.eq
        ctl = (float(eq.newton_tol or ga.newton_tol), float(ga.ROUNDOFF), int(ga.max_iterations),
               int(eq.min_iterations), float(ga.REFRESH_RATE), int(ga.CHECK_EVERY), float(theta), int(checked))
        w, B, (nf, nr), theta_modes = st.modal[:4]
        err = (np.ascontiguousarray(w, dtype=float), np.ascontiguousarray(B, dtype=float), int(nf), int(nr),
               np.ascontiguousarray(st.q_ref(), dtype=float), float(cfg.atol), float(cfg.rtol), float(self.floor),
               float(self.resolve_frac), float(self.resolve_factor * cfg.cutoff), float(ga.error_coefficient),
               comp.th, np.ascontiguousarray(theta_modes, dtype=float), float(self.move))
        drive = (comp.th, comp.unlocked, comp.mode_codes(), comp.kv, comp.kp, comp.kd, comp.lim, float(SATURATION_KNEE))
        P = np.ascontiguousarray(st.modal[5], dtype=float)
        reason, t, h, theta, checked, accepted, rejected, its, residuals = run_steps(
            state, float(st.time), float(h), float(stop), float(st.max_step), self.MAX_STEPS,
            tuple(ga.coefficients(n)), jac, (LU, piv, lu_h), ctl, err, comp.inertia, comp.springs, drive, comp.base,
            pc, (te, k, Qs, Vs, P, servo, free),
            (ledger is not None, ledger if ledger is not None else np.zeros(4), float(energy_ledger.SLACK)))
        self.reasons[STOP_REASONS[reason]] += 1
        self.accepted += accepted
        ga.set_chord(((LU, piv), float(lu_h[0])) if lu_h[0] > 0 else None, theta, checked, stale=reason == 4)
        ga.n_residuals += residuals
        if accepted:
            st.q, st.v, st.qdd, st.a = (state[i].copy() for i in range(4))
            st.time = t
            st.n_steps += accepted
            st.n_rhs += its
        st.n_rejected += rejected
        return h
