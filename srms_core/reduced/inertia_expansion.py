"""The fast path of the reduced model: the exact expansion of its mass matrix,
M(q) = M_c + sum_t f_t(q) M_t (Eq. 27).

f_t = 1, cos or sin of an angle difference times 1, eta_k or eta_k eta_l, with
constant matrices M_t enumerated once per mode set from the shape integrals
(:mod:`srms_core.reduced.shape_integrals`); h from the Christoffel form with the analytic
dM/dq = sum_t M_t grad f_t.  One right-hand side is a few small numpy operations
(no shape evaluation, no quadrature); :mod:`srms_core.reduced.kernels` runs the same
formulas compiled.  The reference it is checked against is the Jacobian (Kane)
form of :mod:`srms_core.reduced.kinematics`.
"""
from __future__ import annotations

import numpy as np

__all__ = ["InertiaExpansion", "ExpansionView"]


class InertiaExpansion:
    """M(q) = M_const + sum_t f_t(q) M_t, exactly, with f_t = trig_t * mono_t.

    Every body-point velocity is a sum of terms ``(unit vector E or N of one of the
    angles [0, phi, alpha1, alpha2, alpha3]) x (a row of q') x (1 or one eta)``, so
    |v|^2 needs only 1, cos and sin of angle differences times 1, eta_k or
    eta_k eta_l.  This class enumerates those terms once (symbolically, with the
    shape integrals S as weights) and stores one constant matrix M_t per feature.
    Then (Christoffel form of Eq. 27, with dM/dq = sum_t M_t grad f_t)

        h = sum_t (grad f_t . q') M_t q' - 1/2 sum_t (q'^T M_t q') grad f_t.

    Parameters
    ----------
    model : srms_core.reduced.tangent_model.ReducedModel
        Its layout, angle gradients, shape integrals and constant mass.
    """

    def __init__(self, model: "ReducedModel"):
        lay, arm, nq = model.layout, model.arm, model.nq
        fs = model.foreshortening
        nqe = nq + (2 if fs else 0)                 # + the tip shortenings u1, u2 (foreshortening)
        I = np.eye(nqe)

        def pad(r):
            return np.concatenate([r, np.zeros(nqe - nq)])

        g1, g2, g3 = pad(model.g1), pad(model.g2), pad(model.g3)
        G = np.zeros((5, nqe))                      # angle rows: 0 (inertial x axis), phi, alpha1..3
        if model.free:
            G[1, 2] = 1.0
        G[2], G[3], G[4] = g1, g2, g3
        zq = np.concatenate([lay.eta1, lay.eta2] + ([np.array([nq, nq + 1])] if fs else []))  # q index of z[1:]
        zof = {int(j): r + 1 for r, j in enumerate(zq)}
        acc: dict = {}

        def add(w, p, q):
            (ap, kp, rp, zp), (aq, kq, rq, zq_) = p, q
            if ap == aq:
                if kp != kq:
                    return                           # E . N of one angle = 0
                key, sgn = ("1",), 1.0
            else:
                lo, hi = min(ap, aq), max(ap, aq)
                if kp == kq:
                    key, sgn = ("c", lo, hi), 1.0    # E_p.E_q = N_p.N_q = cos(a_p - a_q)
                else:                                # E_p.N_q = sin(a_p - a_q) = -N_p.E_q
                    sgn = (1.0 if kp == "E" else -1.0) * (1.0 if ap == lo else -1.0)
                    key = ("s", lo, hi)
            k = (key, tuple(sorted((zp, zq_))))
            acc[k] = acc.get(k, 0.0) + (w * sgn) * np.outer(rp, rq)

        def scaled(terms, s):
            return [(a, k, s * r, z) for (a, k, r, z) in terms]

        def merge(terms):
            out: dict = {}
            for a, k, r, z in terms:
                out[(a, k, z)] = out.get((a, k, z), 0.0) + r
            return [(a, k, r, z) for (a, k, z), r in out.items() if np.any(r)]

        if model.free:
            O = [(0, "E", I[0], 0), (0, "N", I[1], 0), (1, "N", -arm.dy * I[2], 0)]
        else:
            O = []
        for li, (ang, g, idx, ints) in enumerate(((2, g1, lay.eta1, model.i1), (3, g2, lay.eta2, model.i2))):
            u = [O, [(ang, "N", g, 0)]]
            for j in idx:
                u.append([(ang, "N", I[j], 0), (ang, "E", -g, zof[int(j)])])
            for a in range(len(u)):
                for b in range(len(u)):
                    if ints.S[a, b] != 0.0:
                        for p in u[a]:
                            for q in u[b]:
                                add(ints.S[a, b], p, q)
            O = merge([t for a in range(len(u)) for t in scaled(u[a], ints.tip[a])])
            if fs:
                # tip at (L - u) E + w(L) N: velocity -u' E - u alpha' N (the link's own
                # mass points are not shortened: see ReducedModel)
                ui = nq + li
                O = merge(O + [(ang, "E", -I[ui], 0), (ang, "N", -g, zof[ui])])
        Gp = merge(O + [(4, "N", model.c * g3, 0)])
        for p in Gp:
            for q in Gp:
                add(arm.Mp, p, q)

        keys = [k for k, v in acc.items() if np.max(np.abs(v)) > 0.0]
        pairs = sorted({k[0][1:] for k in keys if k[0][0] != "1"})
        npair = len(pairs)

        def trig_index(tk):               # layout of the trig vector: [1, cos(pairs), sin(pairs)]
            if tk[0] == "1":
                return 0
            return 1 + pairs.index(tk[1:]) + (npair if tk[0] == "s" else 0)

        mono_keys = sorted({k[1] for k in keys})
        self.n_features = len(keys)
        self.Mt = np.array([0.5 * (acc[k] + acc[k].T) for k in keys])          # (nt, nq, nq)
        self.Mflat = self.Mt.reshape(len(keys), -1)
        self.ti = np.array([trig_index(k[0]) for k in keys], dtype=int)
        self.mi = np.array([mono_keys.index(k[1]) for k in keys], dtype=int)
        lo = np.array([p[0] for p in pairs], dtype=int).reshape(-1)
        hi = np.array([p[1] for p in pairs], dtype=int).reshape(-1)
        self.Gpair = (G[lo] - G[hi]).reshape(npair, nqe)    # d(a_lo - a_hi)/dq
        self._trig_kind = np.array([0] + [1] * npair + [2] * npair)       # 1, cos, sin
        # monomials z_r z_s with z = [1, eta...]
        zr = np.array([k[0] for k in mono_keys], dtype=int)
        zs = np.array([k[1] for k in mono_keys], dtype=int)
        self._zr, self._zs = zr, zs
        self._zq = zq.astype(int)
        Mc = np.zeros((nqe, nqe))
        Mc[:nq, :nq] = model.M_const
        self.M_const = Mc
        self.nqe = nqe
        self.view = self.restrict(None, None)

    def restrict(self, T=None, q0=None) -> "ExpansionView":
        """The expansion in coordinates x with q = q0 + T x (T (nq, nx), q0 (nq,));
        None: x = q."""
        return ExpansionView(self, T, q0)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q), shape (nq, nq)."""
        return self.view.mass_matrix(q)

    def mass_and_bias(self, q, qd):
        """(M (nq, nq), h (nq,), Mq (nt, nq), F (nt, nq)) at (q, q'): Mq_t = M_t q',
        F = grad f."""
        return self.view.mass_and_bias(q, qd)


class ExpansionView:
    """:class:`InertiaExpansion` in affine coordinates q = q0 + T x (precomputed once,
    so that one evaluation costs a few small numpy operations).

    Attributes
    ----------
    Mt : ndarray (nt, nx, nx)  T^T M_t T
    Mflat : ndarray (nt, nx*nx)
    M_const : ndarray (nx, nx)
    """

    def __init__(self, ex: InertiaExpansion, T=None, q0=None):
        nq = ex.M_const.shape[0]
        T = np.eye(nq) if T is None else np.asarray(T, dtype=float)
        q0 = np.zeros(nq) if q0 is None else np.asarray(q0, dtype=float)
        nx = T.shape[1]
        self.nx = nx
        self.T = T
        self.Mt = np.einsum("ia,tij,jb->tab", T, ex.Mt, T)
        self.Mflat = self.Mt.reshape(len(self.Mt), -1)
        self.M_const = T.T @ ex.M_const @ T
        self.d0 = ex.Gpair @ q0                       # angle differences at x = 0
        self.Gp = ex.Gpair @ T
        self.Tz = T[ex._zq]                           # eta = Tz x (q0 has no eta part)
        self.e0 = q0[ex._zq]
        Dz = np.vstack([np.zeros((1, nx)), self.Tz])  # d z / dx, z = [1, eta]
        z0 = np.concatenate([[1.0], self.e0])
        ti, mi = ex.ti, ex.mi
        nt = len(ti)
        R_t, S_t = ex._zr[mi], ex._zs[mi]
        # per feature t: trig_t = cos(A_t . x + b_t) (cos, sin = cos(. - pi/2), 1 = cos 0),
        # d trig_t / dx = cos(A_t . x + b_t + pi/2) A_t;  z_r, z_s affine in x
        kind = ex._trig_kind[ti]
        GT = np.vstack([np.zeros((1, nx)), self.Gp, self.Gp])[ti]           # (nt, nx)
        b = np.concatenate([[0.0], self.d0, self.d0])[ti] - np.where(kind == 2, 0.5 * np.pi, 0.0)
        self._Ac = np.vstack([GT, GT, GT])                                  # phases [d/dx, value, value]
        self._bc = np.concatenate([b + 0.5 * np.pi, b, b])
        self._Az = np.vstack([Dz[R_t], Dz[S_t]])
        self._bz = np.concatenate([z0[R_t], z0[S_t]])
        self._stack = np.ascontiguousarray(np.stack([GT, Dz[R_t], Dz[S_t]], axis=1))  # (nt, 3, nx)
        self._GT, self._Ar, self._As = GT, np.ascontiguousarray(Dz[R_t]), np.ascontiguousarray(Dz[S_t])
        self._Mt2 = self.Mt.reshape(-1, nx)
        self._nt = nt

    def features(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(f (nt,), df/dx (nt, nx)) at x."""
        nt = self._nt
        c = np.cos(self._bc + self._Ac @ x)           # [d trig, trig, trig]
        z = self._bz + self._Az @ x                   # [z_r, z_s]
        zr, zs = z[:nt], z[nt:]
        mm = zr * zs
        # F = d trig * mono * GT + trig * z_s * dz_r + trig * z_r * dz_s
        W = (c * np.concatenate((mm, zs, zr))).reshape(3, nt).T
        F = np.matmul(W[:, None, :], self._stack)[:, 0, :]
        return c[nt:2 * nt] * mm, F

    def mass_matrix(self, x) -> np.ndarray:
        """M_x(x) = T^T M(q) T, shape (nx, nx)."""
        f, _ = self.features(np.asarray(x, dtype=float))
        return self.M_const + (f @ self.Mflat).reshape(self.nx, self.nx)

    def mass_and_bias(self, x, xd):
        """(M (nx, nx), h (nx,), Mq (nt, nx), F (nt, nx)) at (x, x'): h = T^T h(q, q'),
        Mq_t = M_t x', F = df/dx (Christoffel form, see InertiaExpansion)."""
        f, F = self.features(x)
        M = self.M_const + (f @ self.Mflat).reshape(self.nx, self.nx)
        Mq = (self._Mt2 @ xd).reshape(-1, self.nx)
        h = (F @ xd) @ Mq - 0.5 * (Mq @ xd) @ F
        return M, h, Mq, F

    def inertial_residual(self, x, xd, xdd, tangent: bool = True):
        """Inertia forces and their exact derivatives at (x, x', x'').

        Returns
        -------
        M : ndarray (nx, nx)
        F : ndarray (nx,)
            M x'' + h(x, x'): the left-hand side of Lagrange's equations (Eq. 27)
            without the potential and applied forces.
        dF_dx, dF_dxd : ndarray (nx, nx) or None
            d F / d x (incl. dM/dx x'' and the velocity terms' configuration
            dependence, from the analytic Hessians of the features) and d F / d x'.
        """
        nt, nx = self._nt, self.nx
        c = np.cos(self._bc + self._Ac @ x)           # [d trig, trig, trig]
        z = self._bz + self._Az @ x                   # [z_r, z_s]
        dtrig, trig = c[:nt], c[nt:2 * nt]
        zr, zs = z[:nt], z[nt:]
        mm = zr * zs
        W = (c * np.concatenate((mm, zs, zr))).reshape(3, nt).T
        Fg = np.matmul(W[:, None, :], self._stack)[:, 0, :]            # grad f (nt, nx)
        f = trig * mm
        M = self.M_const + (f @ self.Mflat).reshape(nx, nx)
        Mv = (self._Mt2 @ xd).reshape(nt, nx)                          # rows M_t x'
        Fv = Fg @ xd
        vMv = Mv @ xd
        F = M @ xdd + Fv @ Mv - 0.5 * vMv @ Fg
        if not tangent:
            return M, F, None, None
        A, Ar, As = self._GT, self._Ar, self._As
        Ma = (self._Mt2 @ xdd).reshape(nt, nx)
        dF_dxd = Mv.T @ Fg + (Fv @ self.Mflat).reshape(nx, nx) - Fg.T @ Mv
        # Hessian of f_t = trig_t z_r z_s: -trig mm A A' + dtrig (A g' + g A') + trig (ar as' + as ar')
        g = zs[:, None] * Ar + zr[:, None] * As
        Av, arv, asv = A @ xd, Ar @ xd, As @ xd
        gv = zs * arv + zr * asv
        Hv = ((-trig * mm * Av)[:, None] * A + dtrig[:, None] * (A * gv[:, None] + g * Av[:, None])
              + trig[:, None] * (Ar * asv[:, None] + As * arv[:, None]))
        w = -0.5 * vMv
        wd, wt = w * dtrig, w * trig
        AwdG = (A * wd[:, None]).T @ g
        ArwtAs = (Ar * wt[:, None]).T @ As
        SH = (A * (-wt * mm)[:, None]).T @ A + AwdG + AwdG.T + ArwtAs + ArwtAs.T
        dF_dx = Ma.T @ Fg + Mv.T @ Hv + SH
        return M, F, dF_dx, dF_dxd
