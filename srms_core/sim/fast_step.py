"""Compiled generalised-alpha Newton iteration (optional: numba).

The same step as :meth:`srms_core.sim.integrators.GeneralizedAlpha.step` on the
equations of :class:`srms_core.sim.equations.Equations` (inertia forces of the
kernel in :mod:`srms_core.reduced.kernels`, joint springs, modal damping, the three
drives, the momentum rows of the free base), as one compiled call per step:
the chord iteration with the stored LU factors of the Newton matrix.  The
Python path is kept; ``test/test_kernels.py`` checks that both give the same
trajectory.
"""
from __future__ import annotations

import math

import numpy as np

from ..reduced import force_kernel, kernels
from ..reduced.joints import SATURATION_KNEE

__all__ = ["AVAILABLE", "Compiled", "error_ratio", "hermite_kernel", "newton_kernel"]

AVAILABLE = kernels.AVAILABLE
#: drive modes as integers
MODE_CODE = {"none": 0, "effort": 1, "velocity": 2, "position": 3}


def _lu_solve(LU, piv, b):
    """x with A x = b from LAPACK getrf factors (row pivots, 0-based)."""
    n = b.shape[0]
    x = b.copy()
    for i in range(n):
        p = piv[i]
        if p != i:
            tmp = x[i]
            x[i] = x[p]
            x[p] = tmp
    for i in range(n):
        acc = x[i]
        for j in range(i):
            acc -= LU[i, j] * x[j]
        x[i] = acc
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for j in range(i + 1, n):
            acc -= LU[i, j] * x[j]
        x[i] = acc / LU[i, i]
    return x


def _solve3(A, b0, b1, b2, y):
    """y = A^-1 b for a symmetric positive definite A (3, 3) (its leading block): Cholesky."""
    l00 = math.sqrt(A[0, 0])
    l10 = A[1, 0] / l00
    l20 = A[2, 0] / l00
    l11 = math.sqrt(A[1, 1] - l10 * l10)
    l21 = (A[2, 1] - l20 * l10) / l11
    l22 = math.sqrt(A[2, 2] - l20 * l20 - l21 * l21)
    z0 = b0 / l00
    z1 = (b1 - l10 * z0) / l11
    z2 = (b2 - l20 * z0 - l21 * z1) / l22
    y[2] = z2 / l22
    y[1] = (z1 - l21 * y[2]) / l11
    y[0] = (z0 - l10 * y[1] - l20 * y[2]) / l00


def _eom(q, v, a, inertia, springs, drive, base, R):
    """R(q, q', q'') of the equations of motion (see equations.Equations.residual), into R;
    the configuration's arrays in the tuples of :class:`Compiled` (``inertia``, ``springs``,
    ``drive``, ``base``).  The inertia forces from the force-only kernel
    (:mod:`srms_core.reduced.force_kernel`: F = M a + h and, on the free base, M[0:3, :]
    only), into the preallocated arrays of ``inertia``."""
    short, shortening, expansion, layout, work, F, Mb, y = inertia
    K, qh, C, has_c = springs
    th, unlocked, modes, setp, kv, kp, kd, lim, knee_frac = drive
    free, p0 = base
    n = q.shape[0]
    if short:
        force_kernel.force_shortened(q, v, a, free, shortening, expansion, layout, work, F, Mb)
    else:
        force_kernel.force_kernel(q, v, a, free, expansion, layout, work, F, Mb)
    for i in range(n):
        acc = F[i]
        for j in range(n):
            acc += K[i, j] * (q[j] - qh[j])
            if has_c:
                acc += C[i, j] * v[j]
        R[i] = acc
    for j in range(3):
        m = modes[j]
        if not unlocked[j] or m == 0:
            continue
        k = th[j]
        if m == 1:
            tau = setp[j]
        else:
            if m == 2:
                tau = kv[j] * (setp[j] - v[k])
            else:
                tau = kp[j] * (setp[j] - q[k]) - kd[j] * v[k]
            knee = knee_frac * lim[j]
            if abs(tau) > knee:                            # joints.saturate
                w = lim[j] - knee
                tau = math.copysign(knee + w * math.tanh((abs(tau) - knee) / w), tau)
        R[k] -= tau
    if free:
        # arm rows minus M_ab M_bb^-1 (Shuttle rows); Shuttle rows: the conserved momenta
        _solve3(Mb, R[0], R[1], R[2], y)
        for i in range(3, n):
            R[i] -= Mb[0, i] * y[0] + Mb[1, i] * y[1] + Mb[2, i] * y[2]
        p_0 = p_1 = p_2 = 0.0
        for j in range(n):
            p_0 += Mb[0, j] * v[j]
            p_1 += Mb[1, j] * v[j]
            p_2 += Mb[2, j] * v[j]
        R[0] = p_0 - p0[0]
        R[1] = p_1 - p0[1]
        R[2] = p_2 + q[0] * p_1 - q[1] * p_0 - p0[2]


def _newton(q, v, qdd, a, h, coef, lu, control, inertia, springs, drive, base, out):
    """The chord iteration of one step from (q, q', q'', a) (n,) each, step h [s].  Returns
    (iterations, status, theta, measured): status 0 converged, 1 slow (a fresh Jacobian is
    wanted), 2 diverged; measured: the contraction theta was measured in this call.
    out (4, n) receives q1, q'1, q''1, a1.  Tuples: ``coef`` the method's (alpha_m,
    alpha_f, beta, gamma) (n,) each, ``lu`` the Newton matrix's (LU, pivots), ``control``
    (tol, roundoff, max_it, min_it, theta, early, refresh) of the iteration, and the
    configuration's ``inertia``, ``springs``, ``drive``, ``base`` (:func:`_eom`)."""
    am, af, bet, gam = coef
    LU, piv = lu
    tol, roundoff, max_it, min_it, theta, early, refresh = control
    n = q.shape[0]
    k = np.empty(n)
    scale = np.empty(n)
    base_q = np.empty(n)
    base_v = np.empty(n)
    a_hist = np.empty(n)
    for i in range(n):
        k[i] = (1.0 - af[i]) / (1.0 - am[i])
        scale[i] = k[i] * max(bet[i], gam[i]) * h * h / max(1.0, abs(q[i]))
        base_q[i] = q[i] + h * v[i] + h * h * (0.5 - bet[i]) * a[i]
        base_v[i] = v[i] + h * (1.0 - gam[i]) * a[i]
        a_hist[i] = (af[i] * qdd[i] - am[i] * a[i]) / (1.0 - am[i])
    x = qdd.copy()
    q1 = np.empty(n)
    v1 = np.empty(n)
    a1 = np.empty(n)
    R = np.empty(n)
    prev = 1e300
    it = 0
    status = 0
    measured = False
    while True:
        for i in range(n):
            a1[i] = a_hist[i] + k[i] * x[i]
            q1[i] = base_q[i] + h * h * bet[i] * a1[i]
            v1[i] = base_v[i] + h * gam[i] * a1[i]
        _eom(q1, v1, x, inertia, springs, drive, base, R)
        for i in range(n):
            R[i] = -R[i]
        dx = _lu_solve(LU, piv, R)
        size = 0.0
        for i in range(n):
            x[i] += dx[i]
            ad = scale[i] * abs(dx[i])
            if not ad <= size:                     # a NaN too: it must not pass for converged
                size = ad
        it += 1
        if not math.isfinite(size):
            status = 2
            break
        if it == 2 and prev > roundoff * tol:      # a ratio of rounding errors is no rate
            theta = max(size / prev, 1e-8)
            measured = True
        if size <= tol and it >= min_it:
            break
        if min_it < 2 and theta < 0.5 and size * theta / (1.0 - theta) <= tol and it >= min_it and (it >= 2 or early):
            break
        if it >= 2 and size >= prev and size <= roundoff * tol:
            break
        if it >= max_it or (it >= 2 and theta > refresh):
            status = 1
            break
        prev = size
    for i in range(n):
        a1[i] = a_hist[i] + k[i] * x[i]
        out[0, i] = base_q[i] + h * h * bet[i] * a1[i]
        out[1, i] = base_v[i] + h * gam[i] * a1[i]
        out[2, i] = x[i]
        out[3, i] = a1[i]
    return it, status, theta, measured


def _error_ratio(w, B, nf, nr, q, qref, qd, e, atol, rtol, floor_frac, resolve_frac, resolve_max):
    """The local error against the tolerance in the modal energy norm: the
    arithmetic of :func:`srms_core.sim.error_modes.error_ratio` (srms_core.sim.stepping.Stepper.error_norm explains it)
    as one compiled call.  w (nf + nh,) [rad/s], B (nf + nr + nh, n)."""
    k, n = B.shape
    z = np.empty(k)
    zd = np.empty(k)
    ez = np.empty(k)
    for i in range(k):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for j in range(n):
            b = B[i, j]
            s0 += b * (q[j] - qref[j])
            s1 += b * qd[j]
            s2 += b * e[j]
        z[i] = s0
        zd[i] = s1
        ez[i] = s2
    amp = np.zeros(k)
    top = 0.0
    for i in range(k):
        if i < nf:
            amp[i] = math.hypot(w[i] * z[i], zd[i])
        elif i >= nf + nr:
            amp[i] = math.hypot(w[i - nr] * z[i], zd[i])
        if amp[i] > top:
            top = amp[i]
    floor = floor_frac * top
    r = 0.0
    size = 0.0
    if top > 0.0:
        for i in range(nf + nr, k):
            if amp[i] >= resolve_frac * top and w[i - nr] <= resolve_max:
                r = max(r, w[i - nr] * abs(ez[i]) / (atol + rtol * amp[i]))
    for i in range(nf):
        if amp[i] >= floor:
            r = max(r, w[i] * abs(ez[i]) / (atol + rtol * amp[i]))
        size = max(size, amp[i] / w[i])
    for i in range(nf, nf + nr):
        size = max(size, abs(z[i]))
    for i in range(nf, nf + nr):
        r = max(r, abs(ez[i]) / (atol + rtol * max(abs(z[i]), floor_frac * size)))
    return r


def _hermite(q0, v0, a0, q1, v1, a1, h, s, cubic, quintic_basis, cubic_basis, Q, V):
    """The interpolant of :func:`srms_core.sim.readout.hermite` at the samples s (m,) of a
    step, into Q and V (m, n), with readout's bases (6, 6) of the end values (q0,
    q1 - q0, h q0', h q1', h^2 q0'', h^2 q1''): quintic, cubic where ``cubic``."""
    n = q0.shape[0]
    wq = np.empty((2, 6))
    wv = np.empty((2, 6))
    x = np.empty(6)
    for i in range(s.shape[0]):
        for b in range(2):
            B = quintic_basis if b == 0 else cubic_basis
            for c in range(6):
                p = 0.0                                  # sum_k B[c, k] s^k and its s-derivative
                dp = 0.0
                for k in range(5, -1, -1):
                    dp = dp * s[i] + p
                    p = p * s[i] + B[c, k]
                wq[b, c] = p
                wv[b, c] = dp / h
        for j in range(n):
            x[0] = q0[j]
            x[1] = q1[j] - q0[j]
            x[2] = h * v0[j]
            x[3] = h * v1[j]
            x[4] = h * h * a0[j]
            x[5] = h * h * a1[j]
            b = 1 if cubic[j] else 0
            acc_q = 0.0
            acc_v = 0.0
            for c in range(6):
                acc_q += wq[b, c] * x[c]
                acc_v += wv[b, c] * x[c]
            Q[i, j] = acc_q
            V[i, j] = acc_v


if AVAILABLE:  # pragma: no branch
    import numba
    _lu_solve = numba.njit(cache=True)(_lu_solve)
    _solve3 = numba.njit(cache=True)(_solve3)
    _eom = numba.njit(cache=True)(_eom)
    _newton_c = numba.njit(cache=True)(_newton)
    #: the chord iteration of one step, compiled (srms_core.sim.compiled_loop calls it)
    newton_kernel = _newton_c
    error_ratio = numba.njit(cache=True)(_error_ratio)
    hermite_kernel = numba.njit(cache=True)(_hermite)
else:
    error_ratio = hermite_kernel = newton_kernel = None


class Compiled:
    """The arrays of one configuration (model, springs, damping, drives) in the
    layout of the compiled step, grouped in the tuples the kernels take (``inertia``:
    the sparse inertia expansion with the foreshortening arrays, ``springs``: stiffness,
    held coordinates and damping, ``drive``: the drives' gains and limits with the modes
    and setpoints of the step, ``base``: the free base's momentum rows); rebuilt when the
    configuration changes."""

    def __init__(self, eq):
        m = eq.m
        sp = m.sparse_expansion
        short = sp.shortening is not None
        none = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, 0)), np.zeros((0, 0)))
        force = force_kernel.ForceLayout(sp)
        n = m.nq
        # the force-only kernel's layout and scratch, and F, M[0:3, :], the 3x3 solve's (n,), (3, n), (3,)
        self.inertia = (short, sp.shortening if short else none, sp.arrays, force.arrays, force.work, np.zeros(n),
                        np.zeros((3, n)), np.zeros(3))
        self.K = np.ascontiguousarray(m.K)
        self.qh = np.ascontiguousarray(eq.q_held)
        self.set_damping(eq.C)
        self.th = np.ascontiguousarray(m.layout.theta, dtype=np.int64)
        self.unlocked = np.ascontiguousarray(eq.unlocked, dtype=np.bool_)
        p = eq.drives.params
        self.kv, self.kp, self.kd, self.lim = (np.ascontiguousarray(x, dtype=float) for x in
                                               (p.rate_gain, p.position_kp, p.position_kd, p.torque_limit))
        self.base = (bool(eq.momentum_rows),
                     np.ascontiguousarray(eq.p0 if eq.p0 is not None else np.zeros(3), dtype=float))
        self.drives = eq.drives

    def set_damping(self, C) -> None:
        has_c = C is not None
        self.springs = (self.K, self.qh, np.ascontiguousarray(C) if has_c else np.zeros((1, 1)), has_c)

    def mode_codes(self) -> np.ndarray:
        """The drives' modes as MODE_CODE integers (3,)."""
        key = tuple(self.drives.mode)
        if getattr(self, "_modes_key", None) != key:                # the modes change with a command only
            self._modes_key, self._modes = key, np.array([MODE_CODE[x] for x in key], dtype=np.int64)
        return self._modes

    def newton(self, q, v, qdd, a, h, t1, coef, lu, control):
        """One step's chord iteration (:func:`_newton`) with the drives' modes and setpoints
        at ``t1`` [s]: (out (4, n), iterations, status, theta, measured)."""
        p = self.drives.profile
        setp = np.array([p[0](t1), p[1](t1), p[2](t1)], dtype=float)
        drive = (self.th, self.unlocked, self.mode_codes(), setp, self.kv, self.kp, self.kd, self.lim, SATURATION_KNEE)
        out = np.empty((4, len(q)))
        it, status, theta, measured = _newton_c(q, v, qdd, a, h, tuple(coef), tuple(lu), control, self.inertia,
                                                self.springs, drive, self.base, out)
        return out, it, status, theta, measured
