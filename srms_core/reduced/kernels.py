"""Compiled kernel of the inertia forces (optional: numba).

:meth:`srms_core.reduced.inertia_expansion.ExpansionView.inertial_residual` evaluates M(q), M q'' + h and
their derivatives with a few dozen small numpy operations; for the sizes of the
reduced model (50-130 features, 11-16 coordinates) their call overhead, not
the arithmetic, is the cost.  With numba installed (the ``fast`` extra) the same
formulas run as one compiled loop over the features, each with its sparse
constant matrix M_t; ``bench/bench_simulate.py`` measures the gain and
``test/test_kernels.py`` checks that both paths agree to rounding.
``SRMS_NUMBA=0`` in the environment selects the numpy path.
"""
from __future__ import annotations

import math
import os

import numpy as np

__all__ = ["AVAILABLE", "SparseExpansion", "enabled", "phases", "residual_kernel", "shortened_kernel"]

try:  # pragma: no cover - depends on the environment
    if os.environ.get("SRMS_NUMBA", "1") == "0":
        raise ImportError("disabled by SRMS_NUMBA=0")
    import numba
    AVAILABLE = True
except ImportError:  # pragma: no cover
    numba = None
    AVAILABLE = False


def enabled() -> bool:
    """True when the compiled kernel is in use."""
    return AVAILABLE


def phases(q, v, GT, gptr, gidx, phase0, prep, cph, sph, avp):
    """Every distinct phase p of the features (``prep[p]`` a feature with it; features with
    the same angle gradient and offset share it) at (q, q'): cph[p] = cos, sph[p] = -sin of
    phase0_t + GT_t . q and avp[p] = GT_t . q', t = prep[p] (evaluated once per phase, not
    per feature: 20 phases for 126 features)."""
    for p in range(prep.shape[0]):
        t = prep[p]
        ph = phase0[t]
        Av = 0.0
        for k in range(gptr[t], gptr[t + 1]):
            j = gidx[k]
            ph += GT[t, j] * q[j]
            Av += GT[t, j] * v[j]
        cph[p] = math.cos(ph)
        sph[p] = -math.sin(ph)
        avp[p] = Av


def _residual(q, v, a, expansion, M, F):
    """M and F = M a + h only, with the sparsity of every feature: O(nonzeros);
    ``expansion`` the arrays of :attr:`SparseExpansion.arrays`."""
    GT, gptr, gidx, phase0, ir, is_, tptr, rows, cols, vals, Mc, pid, prep = expansion
    nt, nx = GT.shape
    for i in range(nx):
        F[i] = 0.0
        for j in range(nx):
            M[i, j] = Mc[i, j]
    cph, sph, avp = np.empty(prep.shape[0]), np.empty(prep.shape[0]), np.empty(prep.shape[0])
    phases(q, v, GT, gptr, gidx, phase0, prep, cph, sph, avp)
    for t in range(nt):
        p = pid[t]
        c, dtr, Av, r, s = cph[p], sph[p], avp[p], ir[t], is_[t]
        zr, zs = (1.0 if r < 0 else q[r]), (1.0 if s < 0 else q[s])
        mm = zr * zs
        f = c * mm
        Fv = dtr * mm * Av
        if r >= 0:
            Fv += c * zs * v[r]
        if s >= 0:
            Fv += c * zr * v[s]
        vMv = 0.0
        for k in range(tptr[t], tptr[t + 1]):
            i, j, w = rows[k], cols[k], vals[k]
            M[i, j] += f * w
            wv = w * v[j]
            vMv += v[i] * wv
            F[i] += Fv * wv                       # h: (grad f . v) M_t v
        hw = -0.5 * vMv                           # h: -1/2 (v^T M_t v) grad f
        for k in range(gptr[t], gptr[t + 1]):
            j = gidx[k]
            F[j] += hw * dtr * mm * GT[t, j]
        if r >= 0:
            F[r] += hw * c * zs
        if s >= 0:
            F[s] += hw * c * zr
    for i in range(nx):
        acc = 0.0
        for j in range(nx):
            acc += M[i, j] * a[j]
        F[i] += acc


def _kernel(q, v, a, tangent, expansion, M, F, Kx, Cv):
    """Fill M, F = M a + h and (tangent) Kx = dF/dq, Cv = dF/dq' in place.

    ``expansion`` = (GT, gptr, gidx, phase0, ir, is_, tptr, rows, cols, vals, Mc)
    (:attr:`SparseExpansion.arrays`). Feature t: f_t = cos(phase0_t + GT_t . q) z_r z_s
    with z = 1 (index -1) or q[index]; M_t in rows/cols/vals[tptr[t]:tptr[t+1]] (full
    symmetric storage); gidx[gptr[t]:gptr[t+1]] the nonzero columns of GT_t."""
    if not tangent:
        residual_kernel(q, v, a, expansion, M, F)
        return
    GT, gptr, gidx, phase0, ir, is_, tptr, rows, cols, vals, Mc, pid, prep = expansion
    nt, nx = GT.shape
    for i in range(nx):
        for j in range(nx):
            M[i, j] = Mc[i, j]
            if tangent:
                Kx[i, j] = 0.0
                Cv[i, j] = 0.0
    work = np.zeros((6, nx))              # h, the feature's gradient g, d(z_r z_s)/dq, M_t v, M_t a, H_t v
    h, g, gm, Mv, Ma, Hv = work[0], work[1], work[2], work[3], work[4], work[5]
    cph, sph, avp = np.empty(prep.shape[0]), np.empty(prep.shape[0]), np.empty(prep.shape[0])
    phases(q, v, GT, gptr, gidx, phase0, prep, cph, sph, avp)
    for t in range(nt):
        p = pid[t]
        c, dtr, Av, r, s = cph[p], sph[p], avp[p], ir[t], is_[t]
        zr, zs = (1.0 if r < 0 else q[r]), (1.0 if s < 0 else q[s])
        mm = zr * zs
        f = c * mm
        for j in range(nx):
            gm[j] = 0.0
        if r >= 0:
            gm[r] += zs
        if s >= 0:
            gm[s] += zr
        Fv = 0.0
        gv = 0.0
        for j in range(nx):
            g[j] = dtr * mm * GT[t, j] + c * gm[j]
            Fv += g[j] * v[j]
            gv += gm[j] * v[j]
            Mv[j] = 0.0
            Ma[j] = 0.0
        for k in range(tptr[t], tptr[t + 1]):
            i, j, w = rows[k], cols[k], vals[k]
            M[i, j] += f * w
            Mv[i] += w * v[j]
            if tangent:
                Ma[i] += w * a[j]
                Cv[i, j] += Fv * w
        vMv = 0.0
        for j in range(nx):
            vMv += v[j] * Mv[j]
        for j in range(nx):
            h[j] += Fv * Mv[j] - 0.5 * vMv * g[j]
        if tangent:
            arv = 0.0 if r < 0 else v[r]
            asv = 0.0 if s < 0 else v[s]
            for j in range(nx):
                Hv[j] = -c * mm * GT[t, j] * Av + dtr * (GT[t, j] * gv + gm[j] * Av)
            if r >= 0:
                Hv[r] += c * asv
            if s >= 0:
                Hv[s] += c * arv
            w = -0.5 * vMv
            for i in range(nx):
                for j in range(nx):
                    Kx[i, j] += Ma[i] * g[j] + Mv[i] * Hv[j] \
                        + w * (-c * mm * GT[t, i] * GT[t, j] + dtr * (GT[t, i] * gm[j] + gm[i] * GT[t, j]))
                    Cv[i, j] += Mv[i] * g[j] - g[i] * Mv[j]
            if r >= 0 and s >= 0:
                Kx[r, s] += w * c
                Kx[s, r] += w * c
    for i in range(nx):
        acc = h[i]
        for j in range(nx):
            acc += M[i, j] * a[j]
        F[i] = acc


def _extended(q, v, a, shortening, qe, ve, ae, Ds, Dv, Da):
    """The foreshortened model's extended coordinates [q, u1, u2], u_l = 1/2 eta_l^T D_l eta_l,
    with their rates and accelerations into qe, ve, ae (nq + 2,), and the rows D_l eta_l,
    D_l eta_l', D_l eta_l'' into Ds, Dv, Da (2, nq) (zero off the eta indices): the chain rule
    of :func:`_shortened` and of the force kernel's foreshortened form."""
    i1, i2, D1, D2 = shortening
    nq = q.shape[0]
    for i in range(nq):
        qe[i] = q[i]
        ve[i] = v[i]
        ae[i] = a[i]
        for l in range(2):
            Ds[l, i] = 0.0
            Dv[l, i] = 0.0
            Da[l, i] = 0.0
    for l in range(2):
        ii = i1 if l == 0 else i2
        D = D1 if l == 0 else D2
        n = ii.shape[0]
        sh, sv, sa, vDv = 0.0, 0.0, 0.0, 0.0
        for k in range(n):
            de, dv, da = 0.0, 0.0, 0.0
            for m in range(n):
                de += D[k, m] * q[ii[m]]
                dv += D[k, m] * v[ii[m]]
                da += D[k, m] * a[ii[m]]
            Ds[l, ii[k]] = de
            Dv[l, ii[k]] = dv
            Da[l, ii[k]] = da
            sh += 0.5 * q[ii[k]] * de
            sv += de * v[ii[k]]
            sa += de * a[ii[k]]
            vDv += v[ii[k]] * dv
        qe[nq + l] = sh
        ve[nq + l] = sv
        ae[nq + l] = sa + vDv


def _shortened(q, v, a, tangent, shortening, expansion, M, F, Kq, Cq):
    """The foreshortened model's forces in q from the kernel in the extended
    coordinates [q, u1, u2], u_i = 1/2 eta_i^T D_i eta_i (chain rule through
    J = d[q, u]/dq = [I; Ds]; see ReducedModel.inertial_residual); ``shortening`` = (i1, i2, D1,
    D2) (:attr:`SparseExpansion.shortening`), ``expansion`` as for :func:`_kernel`."""
    i1, i2, D1, D2 = shortening
    nq = q.shape[0]
    ne = nq + 2
    idx = (i1, i2)
    Ds = np.empty((2, nq))
    Dv = np.empty((2, nq))
    Da = np.empty((2, nq))
    qe = np.empty(ne)
    ve = np.empty(ne)
    ae = np.empty(ne)
    extended(q, v, a, shortening, qe, ve, ae, Ds, Dv, Da)
    Me = np.empty((ne, ne))
    Fe = np.empty(ne)
    Ke = np.empty((ne, ne)) if tangent else np.empty((1, 1))
    Ce = np.empty((ne, ne)) if tangent else np.empty((1, 1))
    _KERNEL(qe, ve, ae, tangent, expansion, Me, Fe, Ke, Ce)
    # M = J^T Me J, F = J^T Fe
    for i in range(nq):
        F[i] = Fe[i] + Ds[0, i] * Fe[nq] + Ds[1, i] * Fe[nq + 1]
        for j in range(nq):
            acc = Me[i, j]
            for l in range(2):
                acc += Me[i, nq + l] * Ds[l, j] + Ds[l, i] * Me[nq + l, j]
                for m in range(2):
                    acc += Ds[l, i] * Me[nq + l, nq + m] * Ds[m, j]
            M[i, j] = acc
    if not tangent:
        return
    # inner_q = Ke J + Ce_u Dv + Me_u Da ; inner_v = Ce J + 2 Me_u Dv   (rows: extended)
    iq = np.empty((ne, nq))
    iv = np.empty((ne, nq))
    for r in range(ne):
        for j in range(nq):
            aq = Ke[r, j]
            av = Ce[r, j]
            for l in range(2):
                aq += Ke[r, nq + l] * Ds[l, j] + Ce[r, nq + l] * Dv[l, j] + Me[r, nq + l] * Da[l, j]
                av += Ce[r, nq + l] * Ds[l, j] + 2.0 * Me[r, nq + l] * Dv[l, j]
            iq[r, j] = aq
            iv[r, j] = av
    for i in range(nq):
        for j in range(nq):
            Kq[i, j] = iq[i, j] + Ds[0, i] * iq[nq, j] + Ds[1, i] * iq[nq + 1, j]
            Cq[i, j] = iv[i, j] + Ds[0, i] * iv[nq, j] + Ds[1, i] * iv[nq + 1, j]
    for l in range(2):
        ii = idx[l]
        D = D1 if l == 0 else D2
        for k in range(ii.shape[0]):
            for m in range(ii.shape[0]):
                Kq[ii[k], ii[m]] += Fe[nq + l] * D[k, m]


_KERNEL = _kernel          # what _shortened calls (the compiled kernel once compiled)
#: the extended coordinates of the foreshortened model (compiled when numba is available)
extended = _extended
#: M and F = M a + h of the features only (no derivatives), compiled when numba is available
residual_kernel = _residual
#: the foreshortened model's forces (and tangents) in q, compiled when numba is available
shortened_kernel = _shortened
if AVAILABLE:  # pragma: no branch
    phases = numba.njit(cache=True)(phases)          # first: the kernels call the compiled one
    extended = numba.njit(cache=True)(_extended)
    residual_kernel = numba.njit(cache=True)(_residual)
    _compiled = numba.njit(cache=True)(_kernel)
    _KERNEL = _compiled
    shortened_kernel = numba.njit(cache=True)(_shortened)


class SparseExpansion:
    """The features of an identity :class:`~srms_core.reduced.inertia_expansion.ExpansionView` (x = q)
    in the kernel's layout: per feature its angle gradient, phase offset, the two
    monomial indices and its sparse M_t."""

    def __init__(self, view, expansion, shortening=None):
        nt = view._nt
        # (eta1 indices, eta2 indices, D1, D2) when the model is foreshortened
        self.shortening = None if shortening is None else tuple(
            np.ascontiguousarray(x, dtype=np.int64 if k < 2 else float) for k, x in enumerate(shortening))
        self.GT = np.ascontiguousarray(view._GT, dtype=float)
        nz = [np.flatnonzero(row) for row in self.GT]
        self.gptr = np.concatenate([[0], np.cumsum([len(z) for z in nz])]).astype(np.int64)
        self.gidx = np.concatenate(nz + [np.zeros(0)]).astype(np.int64)
        self.phase0 = np.ascontiguousarray(view._bc[nt:2 * nt], dtype=float)
        zq = expansion._zq
        zr, zs = expansion._zr[expansion.mi], expansion._zs[expansion.mi]
        self.ir = np.array([-1 if z == 0 else zq[z - 1] for z in zr], dtype=np.int64)
        self.is_ = np.array([-1 if z == 0 else zq[z - 1] for z in zs], dtype=np.int64)
        rows, cols, vals, ptr = [], [], [], [0]
        for Mt in view.Mt:
            i, j = np.nonzero(Mt)
            rows.append(i)
            cols.append(j)
            vals.append(Mt[i, j])
            ptr.append(ptr[-1] + len(i))
        self.rows = np.concatenate(rows).astype(np.int64)
        self.cols = np.concatenate(cols).astype(np.int64)
        self.vals = np.concatenate(vals).astype(float)
        self.tptr = np.array(ptr, dtype=np.int64)
        self.Mc = np.ascontiguousarray(view.M_const, dtype=float)
        # the distinct phases (angle gradient, offset): pid[t] the phase of feature t, prep[p]
        # the first feature with phase p
        key = {}
        self.pid = np.array([key.setdefault((self.GT[t].tobytes(), self.phase0[t].tobytes()), len(key))
                             for t in range(nt)], dtype=np.int64)
        self.prep = np.array([int(np.flatnonzero(self.pid == p)[0]) for p in range(len(key))], dtype=np.int64)
        self.nx = view.nx
        #: the arrays the kernels take, in their order
        self.arrays = (self.GT, self.gptr, self.gidx, self.phase0, self.ir, self.is_, self.tptr, self.rows, self.cols,
                       self.vals, self.Mc, self.pid, self.prep)

    def inertial_residual(self, q, qd, qdd, tangent: bool = True, compiled: bool = True):
        """(M, F, dF/dq or None, dF/dq' or None), as ExpansionView.inertial_residual (in q:
        for a foreshortened model the reduction from the extended coordinates is
        included)."""
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        qdd = np.ascontiguousarray(qdd, dtype=float)
        fast = compiled and AVAILABLE
        if self.shortening is None:
            nx = self.nx
        else:
            nx = len(q)
        M = np.empty((nx, nx))
        F = np.empty(nx)
        Kx = np.empty((nx, nx)) if tangent else np.empty((1, 1))
        Cv = np.empty((nx, nx)) if tangent else np.empty((1, 1))
        if self.shortening is None:
            (_compiled if fast else _kernel)(q, qd, qdd, bool(tangent), self.arrays, M, F, Kx, Cv)
        else:
            (shortened_kernel if fast else _shortened)(q, qd, qdd, bool(tangent), self.shortening, self.arrays,
                                                       M, F, Kx, Cv)
        return (M, F, Kx, Cv) if tangent else (M, F, None, None)
