"""Compiled force-only kernel of the inertia forces (optional: numba): F = M(q) q'' + h(q, q')
without M(q) q'' as a matrix product, for the residual of the compiled step
(:mod:`srms_core.sim.fast_step`).

The kernels of :mod:`srms_core.reduced.kernels` scatter every nonzero of every feature's
M_t into M[i, j] and F[i] (full symmetric storage, row by row: each F[i] += waits for the
previous store to the same F[i]) and then multiply M by q'' densely.  Here, with
f_t = cos(phase_t) z_r z_s and its gradient g_t (see :func:`kernels._kernel`),

    F = A q'' + B q' - 1/2 sum_t (q'^T M_t q') g_t,   A = M_c + sum_t f_t M_t = M,
    B = sum_t (g_t . q') M_t,

with each position (i <= j) of the union of the symmetric M_t stored once together with the
features that have it: its A and B entries are sums over those features (independent
register sums, no store in between), and the same pass adds w q'_i q'_j (twice off the
diagonal) to each feature's q'^T M_t q'.  The gradient sum is gathered per coordinate too
(grad f_t's nonzeros by column, four partial sums).  The free base's Shuttle block
M[0:3, :] is rows 0..2 of A.  docs/simulator-notes.md has the measured gain; ``test/test_kernels.py`` checks
it against the numpy expansion.
"""
from __future__ import annotations

import numpy as np

from . import kernels

__all__ = ["ForceLayout", "force_kernel", "force_shortened", "mass_product", "BLOCK"]

#: the leading coordinates whose rows of M the free base needs (the Shuttle's x, y, angle)
BLOCK = 3


def _dot(x, idx, w, k0, k1):
    """sum of w[k] x[idx[k]], k0 <= k < k1, in four partial sums."""
    s0 = s1 = s2 = s3 = 0.0
    k = k0
    while k + 3 < k1:
        s0 += w[k] * x[idx[k]]
        s1 += w[k + 1] * x[idx[k + 1]]
        s2 += w[k + 2] * x[idx[k + 2]]
        s3 += w[k + 3] * x[idx[k + 3]]
        k += 4
    while k < k1:
        s0 += w[k] * x[idx[k]]
        k += 1
    return (s0 + s1) + (s2 + s3)


def _force(q, v, a, block, expansion, layout, work, F, Mb):
    """F = M a + h into F (nx,); ``block``: also M[0:BLOCK, :] into Mb (BLOCK, nx).
    ``expansion`` the arrays of :attr:`kernels.SparseExpansion.arrays`, ``layout`` those of
    :attr:`ForceLayout.arrays`, ``work`` :attr:`ForceLayout.work` (scratch)."""
    GT, gptr, gidx, phase0, ir, is_, tptr, rows, cols, vals, Mc, pid, prep = expansion
    pi, pj, pf, pptr, et, ew, gp, gx, gv = layout
    ext, feat, AB, G, ph = work
    X = feat[6]
    fw, fv, em, cr, cs, vm = feat[0], feat[1], feat[2], feat[3], feat[4], feat[5]
    A, B = AB[0], AB[1]
    nt, nx = GT.shape
    kernels.phases(q, v, GT, gptr, gidx, phase0, prep, ph[0], ph[1], ph[2])
    for t in range(nt):                               # f_t, grad f_t . v and the parts of grad f_t
        p = pid[t]
        c, dtr, Av, r, s = ph[0, p], ph[1, p], ph[2, p], ir[t], is_[t]
        zr, zs = (1.0 if r < 0 else q[r]), (1.0 if s < 0 else q[s])
        mm = zr * zs
        Fv = dtr * mm * Av
        if r >= 0:
            Fv += c * zs * v[r]
        if s >= 0:
            Fv += c * zr * v[s]
        fw[t] = c * mm
        fv[t] = Fv
        em[t] = dtr * mm
        cr[t] = c * zs
        cs[t] = c * zr
        vm[t] = 0.0
    fw[nt] = 1.0                                      # the constant part M_c
    fv[nt] = 0.0
    vm[nt] = 0.0
    for i in range(nx):
        for j in range(nx):
            A[i, j] = 0.0
            B[i, j] = 0.0
    # each stored position (i <= j) of the M_t: A = sum_t f_t M_t (= M), B = sum_t (grad f_t . v) M_t,
    # and v^T M_t v (pf: 2 off the diagonal)
    for n in range(pi.shape[0]):
        i = pi[n]
        j = pj[n]
        vv = pf[n] * v[i] * v[j]
        sa0 = sb0 = sa1 = sb1 = 0.0
        k = pptr[n]
        k1 = pptr[n + 1]
        while k + 1 < k1:
            t0 = et[k]
            w0 = ew[k]
            t1 = et[k + 1]
            w1 = ew[k + 1]
            sa0 += w0 * fw[t0]
            sb0 += w0 * fv[t0]
            vm[t0] += w0 * vv
            sa1 += w1 * fw[t1]
            sb1 += w1 * fv[t1]
            vm[t1] += w1 * vv
            k += 2
        if k < k1:
            t0 = et[k]
            w0 = ew[k]
            sa0 += w0 * fw[t0]
            sb0 += w0 * fv[t0]
            vm[t0] += w0 * vv
        sa = sa0 + sa1
        sb = sb0 + sb1
        A[i, j] = sa
        A[j, i] = sa
        B[i, j] = sb
        B[j, i] = sb
    for t in range(nt):                               # h: -1/2 (v^T M_t v) grad f_t, grad f_t's three parts
        hw = -0.5 * vm[t]
        X[3 * t] = hw * em[t]
        X[3 * t + 1] = hw * cr[t]
        X[3 * t + 2] = hw * cs[t]
    for j in range(nx):
        G[j] = _dot(X, gx, gv, gp[j], gp[j + 1])
    for j in range(nx):                               # F = A a + B v + G (A, B symmetric: by columns)
        aj = a[j]
        vj = v[j]
        for i in range(nx):
            G[i] += A[j, i] * aj + B[j, i] * vj
    for i in range(nx):
        F[i] = G[i]
    if block:
        for b in range(BLOCK):
            for j in range(nx):
                Mb[b, j] = A[b, j]


def _force_shortened(q, v, a, block, shortening, expansion, layout, work, F, Mb):
    """:func:`_force` of the foreshortened model in q: the kernel in the extended
    coordinates [q, u1, u2] (see kernels._shortened) and F = J^T Fe, M[0:BLOCK, :] =
    (J^T Me J)[0:BLOCK, :] = Me[0:BLOCK, :] J (no eta index below BLOCK: ForceLayout).
    ``work`` :attr:`ForceLayout.work`, its first array (10 + BLOCK, ne) for qe, ve, ae, Fe, Ds (2),
    Me[0:BLOCK, :] and D eta', D eta'' (2 each; :func:`kernels.extended`)."""
    nq = q.shape[0]
    ext = work[0]
    qe, ve, ae, Fe = ext[0], ext[1], ext[2], ext[3]
    Ds = ext[4:6, :nq]
    Me = ext[6:6 + BLOCK]
    DvDa = ext[6 + BLOCK:10 + BLOCK, :nq]
    kernels.extended(q, v, a, shortening, qe, ve, ae, Ds, DvDa[0:2], DvDa[2:4])
    _FORCE(qe, ve, ae, block, expansion, layout, work, Fe, Me)
    for i in range(nq):
        F[i] = Fe[i] + Ds[0, i] * Fe[nq] + Ds[1, i] * Fe[nq + 1]
    if block:
        for b in range(BLOCK):
            for j in range(nq):
                Mb[b, j] = Me[b, j] + Me[b, nq] * Ds[0, j] + Me[b, nq + 1] * Ds[1, j]


def _mass_product(x, short, work, out):
    """M x into out (nq,), M the mass matrix at the configuration of the kernels' last call
    with ``work`` (its A, which :func:`_force` leaves in the scratch; the foreshortened
    model's A is in the extended coordinates: J^T A J x with that call's J = [I; Ds])."""
    ext, A = work[0], work[2][0]
    nq = x.shape[0]
    if not short:
        for i in range(nq):
            s = 0.0
            for j in range(nq):
                s += A[i, j] * x[j]
            out[i] = s
        return
    ne = nq + 2
    xe = np.empty(ne)
    for i in range(nq):
        xe[i] = x[i]
    u0 = u1 = 0.0
    for j in range(nq):
        u0 += ext[4, j] * x[j]
        u1 += ext[5, j] * x[j]
    xe[nq] = u0
    xe[nq + 1] = u1
    ye = np.empty(ne)
    for i in range(ne):
        s = 0.0
        for j in range(ne):
            s += A[i, j] * xe[j]
        ye[i] = s
    for i in range(nq):
        out[i] = ye[i] + ext[4, i] * ye[nq] + ext[5, i] * ye[nq + 1]


_FORCE = _force
#: M x at the last call's configuration (the energy ledger of the compiled loop)
mass_product = _mass_product
#: F = M a + h (and the free base's rows of M) of the features, compiled when numba is available
force_kernel = _force
#: the same for the foreshortened model, in q
force_shortened = _force_shortened
if kernels.AVAILABLE:  # pragma: no branch
    import numba
    _dot = numba.njit(cache=True, inline="always")(_dot)
    force_kernel = numba.njit(cache=True)(_force)
    _FORCE = force_kernel
    force_shortened = numba.njit(cache=True)(_force_shortened)
    mass_product = numba.njit(cache=True)(_mass_product)


class ForceLayout:
    """The M_t (and M_c, as feature nt) of a :class:`kernels.SparseExpansion` by position:
    ``arrays`` = (i, j, 2 off the diagonal else 1, ptr, features, weights) of the positions
    i <= j, position n's features and weights in [ptr[n], ptr[n + 1]), then (ptr, index,
    weight) of the gradients' entries by coordinate; ``work`` the
    kernels' preallocated scratch (extended coordinates, per feature f_t, g_t . v, the
    parts of g_t and v^T M_t v, A and B, the gradient sum, the phases): one per
    configuration, the kernels are not reentrant."""

    def __init__(self, sparse):
        GT = sparse.GT
        nt, nx = GT.shape
        t_of = np.repeat(np.arange(nt), np.diff(sparse.tptr))
        ci, cj = np.nonzero(sparse.Mc)
        t = np.concatenate([t_of, np.full(len(ci), nt)])
        i = np.concatenate([sparse.rows, ci])
        j = np.concatenate([sparse.cols, cj])
        w = np.concatenate([sparse.vals, sparse.Mc[ci, cj]])
        W = np.zeros((nt + 1, nx, nx))
        W[t, i, j] = w
        if not np.array_equal(W, W.transpose(0, 2, 1)):
            raise ValueError("the force kernel needs symmetric M_t")
        ints = (lambda x: np.ascontiguousarray(x, dtype=np.int64))
        floats = (lambda x: np.ascontiguousarray(x, dtype=float))
        # the stored positions (i <= j), each with its features t (nt: M_c) and weights
        u = i <= j
        o = np.lexsort((t[u], j[u], i[u]))
        tu, iu, ju, wu = t[u][o], i[u][o], j[u][o], w[u][o]
        first = np.flatnonzero(np.r_[True, (iu[1:] != iu[:-1]) | (ju[1:] != ju[:-1])])
        pi, pj = iu[first], ju[first]
        # grad f_t's entries by coordinate j: index 3 t + (0: dtr mm GT[t, j], 1: c z_s at j = r, 2: c z_r at j = s)
        tg, jg = np.nonzero(GT)
        gx = [3 * tg, 3 * np.flatnonzero(sparse.ir >= 0) + 1, 3 * np.flatnonzero(sparse.is_ >= 0) + 2]
        gj = [jg, sparse.ir[sparse.ir >= 0], sparse.is_[sparse.is_ >= 0]]
        gv = [GT[tg, jg], np.ones(len(gj[1])), np.ones(len(gj[2]))]
        gx, gj, gv = (np.concatenate(x) for x in (gx, gj, gv))
        o = np.lexsort((gx, gj))
        self.arrays = (ints(pi), ints(pj), floats(np.where(pi < pj, 2.0, 1.0)), ints(np.r_[first, len(tu)]),
                       ints(tu), floats(wu), ints(np.searchsorted(gj[o], np.arange(nx + 1))), ints(gx[o]), floats(gv[o]))
        self.shortening = sparse.shortening
        self.sparse_arrays = sparse.arrays
        nph = len(sparse.prep)
        if self.shortening is not None and min(np.min(self.shortening[0]), np.min(self.shortening[1])) < BLOCK:
            raise ValueError("an elastic coordinate among the Shuttle's rows")     # M[0:3, :] = Me[0:3, :] J
        self.work = (np.zeros((10 + BLOCK, nx)), np.zeros((7, 3 * nt + 3)), np.zeros((2, nx, nx)), np.zeros(nx),
                     np.zeros((3, nph)))

    def residual(self, q, v, a, block=True, compiled=True):
        """(F, M[0:BLOCK, :] or None) at (q, q', q''), in q (the foreshortened model reduced)."""
        q, v, a = (np.ascontiguousarray(x, dtype=float) for x in (q, v, a))
        n = len(q)
        F = np.empty(n)
        Mb = np.empty((BLOCK, n))
        if self.shortening is None:
            (force_kernel if compiled else _force)(q, v, a, block, self.sparse_arrays, self.arrays, self.work, F, Mb)
        else:
            (force_shortened if compiled else _force_shortened)(q, v, a, block, self.shortening, self.sparse_arrays,
                                                               self.arrays, self.work, F, Mb)
        return F, (Mb if block else None)
