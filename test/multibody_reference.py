"""Independent flexible-multibody reference of the planar SRMS (rigid finite elements).

Written from the physics of ``msg_docs/model.md`` only: no ``srms_core`` code is
used besides the parameter container :class:`srms_core.model.arm.ArmModel`.  It is
geometrically exact (large rotations of every element, the foreshortening of
bent links, centrifugal and Coriolis forces all follow from the kinematics), so
it checks the reduced tangent-frame model of ``srms_core`` -- its mode basis, its
kinematics, its geometric nonlinearity and its time integration -- against a
discretisation that shares none of them.

Discretisation (the classical rigid finite element method)
---------------------------------------------------------
Each link (length L, mass m per length, EI) is cut into ``n`` primary segments of
length l = L / n.  A rotational spring EI / l sits at the middle of each primary
segment (n springs); between the springs lie rigid elements: two end elements of
length l / 2 and n - 1 interior ones of length l (n + 1 in all), each a rigid
bar (mass m l_k, inertia m l_k^3 / 12 about its centre).  The links are exactly
inextensible.  The end elements carry the root and tip tangents, so the joints
connect them directly:

* joint 1: r1 = angle(link 1, root element) - phi_S (fixed base: phi_S = 0);
* joint 2: r2 = angle(link 2, root element) - angle(link 1, tip element);
* joint 3: r3 = phi_P - angle(link 2, tip element) (rigid, massless end effector).

Each joint carries its spring lambda_j about the held angle and, when unlocked,
the gear inertia Ig_j on the relative rotation (energy 1/2 Ig_j r_j'^2); a joint
torque tau_j acts on r_j (equal and opposite on the two bodies).  The payload is
a rigid body (Mp, Ip about G, G at L3 + a from O3); the free-floating Shuttle a
rigid body (Ms, Is) with O1 at Delta_y behind its centre of mass.

Coordinates: absolute angles Theta of every rigid element (links root to tip,
then the payload), preceded for the free base by the Shuttle pose (X, Y, phi_S).
Every mass point is (X, Y) + sum_j W[c, j] E(Theta_j) with constant weights W,
so with A = W^T diag(m) W the kinetic energy has the closed form

    M_ThTh = A o cos(Theta_i - Theta_j) + diag(rotational inertias) + gears,
    h_Th   = (A o sin(Theta_i - Theta_j)) Theta'^2,

and the potential energy is quadratic in Theta (springs on angle differences):
M(q) q'' + h(q, q') + K (q - q_held) = Q(t).  Integration: the HHT-alpha method
(fixed step, Newton on the exact tangent; the stored histories) or scipy's Radau
(implicit Runge-Kutta, order 5, adaptive; smooth inputs only).

Convergence: frequencies converge as c2 l^2 + c4 l^4 + ...; :func:`extrapolate`
removes the leading terms over the meshes n, 2n, 4n (Richardson), for spectra
and for time histories sampled at the same times.  ``python
test/multibody_reference.py`` prints the convergence study.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.integrate
import scipy.linalg

__all__ = ["Chain", "Run", "simulate", "extrapolate", "smooth_bang_bang", "step_bang_bang"]


def _E(a):
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


class Chain:
    """The rigid-finite-element model of one arm and brake configuration.

    Parameters
    ----------
    arm : srms_core.model.arm.ArmModel
        Parameters, brakes, base and the initial (held) joint angles.
    n : int or (int, int)
        Primary segments per link.
    """

    def __init__(self, arm, n=16):
        n1, n2 = (n, n) if np.isscalar(n) else n
        self.arm, self.n = arm, (int(n1), int(n2))
        self.free = arm.base == "free"
        free = self.free
        lengths, masses, inert, springs = [], [], [], []
        links = ((arm.L1, arm.m1, arm.EI1, n1), (arm.L2, arm.m2, arm.EI2, n2))
        self.link_slices = []
        for L, m, EI, nn in links:
            seg = L / nn
            lk = np.full(nn + 1, seg)
            lk[0] = lk[-1] = 0.5 * seg
            start = len(lengths)
            lengths += list(lk)
            masses += list(m * lk)
            inert += list(m * lk**3 / 12.0)
            springs.append(EI / seg)
            self.link_slices.append(slice(start, start + nn + 1))
        na = len(lengths) + 1                     # + the payload angle
        self.ip = na - 1                          # index of phi_P among the angles
        c = arm.L3 + arm.a
        # mass points: element centres, then G; weights W (points, angles)
        npnt = na
        W = np.zeros((npnt, na))
        lengths = np.array(lengths)
        for k in range(len(lengths)):
            W[k, :k] = lengths[:k]
            W[k, k] = 0.5 * lengths[k]
        W[-1, :len(lengths)] = lengths
        W[-1, self.ip] = c
        m_pts = np.concatenate([masses, [arm.Mp]])
        rot = np.concatenate([inert, [arm.Ip]])
        # angle list: [phi_S (free only)] + element angles + phi_P
        off = 1 if free else 0
        nang = na + off
        Wf = np.zeros((npnt, nang))
        Wf[:, off:] = W
        if free:
            Wf[:, 0] = -arm.dy                    # O1 = CM_S - dy E(phi_S)
        self.W, self.m_pts = Wf, m_pts
        A = Wf.T @ (m_pts[:, None] * Wf)
        b = Wf.T @ m_pts                          # first moments
        Irot = np.zeros(nang)
        Irot[off:] = rot
        if free:
            Irot[0] = arm.Is
        # joints: r_j = Theta[a_j] - Theta[b_j] (b_j = None: fixed ground)
        s1, s2 = self.link_slices
        ia = [s1.start + off, s2.start + off, self.ip + off]
        ib = [0 if free else None, s1.stop - 1 + off, s2.stop - 1 + off]
        self.joint_a, self.joint_b = ia, ib
        G = np.zeros((3, nang))                   # r = G Theta
        for j in range(3):
            G[j, ia[j]] = 1.0
            if ib[j] is not None:
                G[j, ib[j]] -= 1.0
        self.Gj = G
        lam = np.asarray(arm.joint_stiffness, float)
        ig = np.asarray(arm.joint_inertia, float)
        Kth = G.T @ (lam[:, None] * G)
        for (sl, kk) in zip(self.link_slices, springs):
            idx = np.arange(sl.start, sl.stop) + off
            for i0, i1 in zip(idx[:-1], idx[1:]):
                Kth[np.ix_([i0, i1], [i0, i1])] += kk * np.array([[1.0, -1.0], [-1.0, 1.0]])
        Mg = G.T @ (ig[:, None] * G)
        self.A, self.b, self.Irot, self.Mgear = A, b, Irot, Mg + np.diag(Irot)
        self.Mtot = float(m_pts.sum() + (arm.Ms if free else 0.0))
        nq = nang + (2 if free else 0)
        self.nq, self.nang, self.off = nq, nang, (2 if free else 0)
        K = np.zeros((nq, nq))
        K[self.off:, self.off:] = Kth
        self.K = K
        # reference (held) configuration: straight links at the arm's joint angles
        self.q_held = self.rigid_q(arm.theta)

    # -- kinematics -------------------------------------------------------------------
    def rigid_q(self, theta, pose=None) -> np.ndarray:
        """Coordinates of the straight arm at joint angles theta (3,) [rad] (Shuttle
        centre of mass at (dy, 0), attitude 0 unless ``pose`` (X, Y, phi))."""
        q = np.zeros(self.nq)
        phi = 0.0
        if self.free:
            pose = (self.arm.dy, 0.0, 0.0) if pose is None else pose
            q[0], q[1], phi = pose
            q[2] = phi
        o = self.off + (1 if self.free else 0)
        a1 = phi + theta[0]
        a2 = a1 + theta[1]
        s1, s2 = self.link_slices
        q[o + s1.start:o + s1.stop] = a1
        q[o + s2.start:o + s2.stop] = a2
        q[o + self.ip] = a2 + theta[2]
        return q

    def mass_matrix(self, q) -> np.ndarray:
        th = q[self.off:]
        d = th[:, None] - th[None, :]
        M = np.empty((self.nq, self.nq))
        Mth = self.A * np.cos(d) + self.Mgear
        if self.free:
            M[0, 0] = M[1, 1] = self.Mtot
            M[0, 1] = M[1, 0] = 0.0
            M[0, 2:] = M[2:, 0] = -self.b * np.sin(th)
            M[1, 2:] = M[2:, 1] = self.b * np.cos(th)
        M[self.off:, self.off:] = Mth
        return M

    def bias(self, q, qd) -> np.ndarray:
        th, w = q[self.off:], qd[self.off:]
        d = th[:, None] - th[None, :]
        h = np.empty(self.nq)
        w2 = w * w
        h[self.off:] = (self.A * np.sin(d)) @ w2
        if self.free:
            h[0] = -np.sum(self.b * np.cos(th) * w2)
            h[1] = -np.sum(self.b * np.sin(th) * w2)
        return h

    def tangent(self, q, qd, qdd):
        """(d(M q'' + h)/dq, dh/dq'), each (nq, nq): the exact Newton matrices of the
        inertia forces at (q, q', q'')."""
        KM, Kh, Ch = self.tangent_parts(q, qd, qdd)
        return KM + Kh, Ch

    def tangent_parts(self, q, qd, qdd):
        """(d(M q'')/dq, dh/dq, dh/dq'), each (nq, nq)."""
        o = self.off
        th, w, a = q[o:], qd[o:], qdd[o:]
        d = th[:, None] - th[None, :]
        AS, AC = self.A * np.sin(d), self.A * np.cos(d)
        w2 = w * w
        KM = np.zeros((self.nq, self.nq))
        Kh = np.zeros((self.nq, self.nq))
        Ch = np.zeros((self.nq, self.nq))
        KM[o:, o:] = -np.diag(AS @ a) + AS * a[None, :]
        Kh[o:, o:] = np.diag(AC @ w2) - AC * w2[None, :]
        Ch[o:, o:] = 2.0 * AS * w[None, :]
        if self.free:
            b, s, c = self.b, np.sin(th), np.cos(th)
            KM[0, o:] = -b * c * a
            KM[1, o:] = -b * s * a
            KM[o:, o:] += np.diag(-b * c * qdd[0] - b * s * qdd[1])
            Kh[0, o:] = b * s * w2
            Kh[1, o:] = -b * c * w2
            Ch[0, o:] = -2.0 * b * c * w
            Ch[1, o:] = -2.0 * b * s * w
        return KM, Kh, Ch

    def joint_angles(self, q) -> np.ndarray:
        """Relative joint rotations r1..r3 (3,) [rad]."""
        return self.Gj @ q[self.off:]

    def points(self, q) -> np.ndarray:
        """Positions (points, 2) [m] of the mass points (element centres, then G)."""
        th = q[self.off:]
        base = q[:2] if self.free else np.zeros(2)
        return base + self.W @ _E(th)

    def payload_deflection(self, q) -> np.ndarray:
        """Elastic deflection of G relative to the rigid arm at the same joint angles,
        (x, y) [m] in the Shuttle frame."""
        arm = self.arm
        th = self.joint_angles(q)
        phi = q[2] if self.free else 0.0
        o1 = (q[:2] - arm.dy * np.array([math.cos(phi), math.sin(phi)])) if self.free else np.zeros(2)
        a = phi + np.cumsum(th)
        g_rigid = o1 + arm.L1 * _E(a[0]) + arm.L2 * _E(a[1]) + (arm.L3 + arm.a) * _E(a[2])
        d = self.points(q)[-1] - g_rigid
        c, s = math.cos(phi), math.sin(phi)
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])

    def energy(self, q, qd, q_held=None) -> float:
        dq = q - (self.q_held if q_held is None else q_held)
        return float(0.5 * qd @ self.mass_matrix(q) @ qd + 0.5 * dq @ self.K @ dq)

    def momentum(self, q, qd) -> np.ndarray:
        """(P_x, P_y, H) about the inertial origin (free base) from the Noether charges."""
        M = self.mass_matrix(q)
        p = M @ qd
        return np.array([p[0], p[1], p[2:].sum() + q[0] * p[1] - q[1] * p[0]])

    def load_vector(self, q, force) -> np.ndarray:
        """Generalised force of a force (2,) [N] at G (inertial frame)."""
        th = q[self.off:]
        Q = np.zeros(self.nq)
        wG = self.W[-1]
        Q[self.off:] = wG * (-np.sin(th) * force[0] + np.cos(th) * force[1])
        if self.free:
            Q[:2] = force
        return Q

    # -- statics and linear modes -------------------------------------------------------------
    def static_deflection(self, force, q_held=None) -> np.ndarray:
        """Equilibrium under a dead force (2,) [N] at G (fixed base), by Newton."""
        if self.free:
            raise ValueError("static deflection needs the fixed base")
        qh = self.q_held if q_held is None else q_held
        q = qh.copy()
        for _ in range(50):
            r = self.K @ (q - qh) - self.load_vector(q, force)
            th = q[self.off:]
            wG = self.W[-1]
            dQ = np.diag(wG * (-np.cos(th) * force[0] - np.sin(th) * force[1]))
            dq = np.linalg.solve(self.K - dQ, -r)
            q += dq
            if np.max(np.abs(dq)) < 1e-15:
                break
        return q

    def frequencies(self, theta=None) -> np.ndarray:
        """All natural frequencies [rad/s] about the straight arm at rest (ascending)."""
        q0 = self.q_held if theta is None else self.rigid_q(theta)
        M = self.mass_matrix(q0)
        d = 1.0 / np.sqrt(np.diag(M))
        Ks, Ms = self.K * d[:, None] * d, M * d[:, None] * d
        mu = scipy.linalg.eigh(Ms, Ks + Ms, eigvals_only=True)[::-1]
        lam = np.where(mu > 0, 1.0 / np.maximum(mu, 1e-300) - 1.0, np.inf)
        return np.sqrt(np.clip(lam, 0.0, None))


@dataclass
class Run:
    """Sampled reference history: ``t`` (n,), joint angles ``theta`` (n, 3) [rad],
    payload-centre deflection ``deflection`` (n, 2) [m, Shuttle frame], Shuttle pose
    (n, 3), ``energy`` (n,) [J], ``momentum`` (n, 3) (free base) and the work of the
    joint torques ``work`` (n,) [J]."""

    t: np.ndarray
    theta: np.ndarray
    deflection: np.ndarray
    pose: np.ndarray
    energy: np.ndarray
    momentum: np.ndarray
    work: np.ndarray
    n_rhs: int


def smooth_bang_bang(t_max: float, t_half: float):
    """Torque of the smooth bang-bang slew: t_max/2 (1 - cos(2 pi t/t_half)) on
    [0, t_half), its negative on [t_half, 2 t_half), zero after [N m]."""
    def tau(t):
        if t < 0 or t >= 2 * t_half:
            return 0.0
        v = 0.5 * t_max * (1.0 - math.cos(2.0 * math.pi * t / t_half))
        return v if t < t_half else -v
    return tau


def step_bang_bang(torque: float, t_half: float):
    """+torque on [0, t_half), -torque on [t_half, 2 t_half), zero after [N m]."""
    def tau(t):
        if t < 0 or t >= 2 * t_half:
            return 0.0
        return torque if t < t_half else -torque
    return tau


def simulate(arm, n, duration, sample_dt, joint=None, torque=None, breaks=(), force=None,
             method="hht", step=5e-4, alpha=-0.3, rtol=1e-8, atol=1e-11) -> Run:
    """Integrate the chain from rest (or from the static deflection under ``force``
    (2,) [N] at G, fixed base) over ``duration`` [s], joint ``joint`` (0..2) driven
    by ``torque(t)`` [N m]; sampled every ``sample_dt`` [s].

    ``method='hht'``: the Hilber-Hughes-Taylor alpha method (fixed ``step`` [s],
    ``alpha`` in [-1/3, 0]; Newton on the exact tangent): second order, with
    numerical dissipation of the stiff element modes that a step torque excites
    (the low modes keep their frequency to (omega step)^2 / 12).
    ``method='radau'``: scipy's Radau (order 5, adaptive, ``rtol``/``atol``;
    ``breaks``: times where the torque is not smooth); it resolves every excited
    mode, so it suits smooth inputs only.
    """
    ch = Chain(arm, n)
    nq = ch.nq
    qh = ch.q_held
    q0 = qh.copy() if force is None else ch.static_deflection(np.asarray(force, float))
    Qj = np.zeros(nq)
    if joint is not None:
        Qj[ch.off:] = ch.Gj[joint]
    tau = (lambda t: 0.0) if joint is None else torque
    ts = np.arange(0.0, duration + 0.5 * sample_dt, sample_dt)
    if method == "radau":
        Y, n_rhs = _radau(ch, q0, Qj, tau, ts, breaks, rtol, atol)
    elif method == "hht":
        Y, n_rhs = _hht(ch, q0, Qj, tau, ts, step, alpha)
    else:
        raise ValueError(f"method must be 'hht' or 'radau', got {method!r}")
    qs, vs = qh + Y[:, :nq], Y[:, nq:2 * nq]
    theta = np.array([ch.joint_angles(q) for q in qs])
    defl = np.array([ch.payload_deflection(q) for q in qs])
    if ch.free:
        pose = qs[:, :3].copy()
        mom = np.array([ch.momentum(q, v) for q, v in zip(qs, vs)])
    else:
        pose = np.tile([arm.dy, 0.0, 0.0], (len(ts), 1))
        mom = np.zeros((len(ts), 3))
    en = np.array([ch.energy(q, v) for q, v in zip(qs, vs)])
    return Run(ts, theta, defl, pose, en, mom, Y[:, -1], n_rhs)


def _forces(ch, q, v, dq, Qj, tq):
    """Generalised forces besides inertia: -h - K dq + tau Qj."""
    return -ch.bias(q, v) - ch.K @ dq + tq * Qj


def _radau(ch, q0, Qj, tau, ts, breaks, rtol, atol):
    nq, qh = ch.nq, ch.q_held
    count = [0]

    # state y = [q - q_held, q', work of the joint torque]: deviations keep the
    # roundoff of the stiff springs far below the error tolerance
    def rhs(t, y):
        count[0] += 1
        dq, v = y[:nq], y[nq:2 * nq]
        q = qh + dq
        tq = tau(t)
        a = scipy.linalg.solve(ch.mass_matrix(q), _forces(ch, q, v, dq, Qj, tq), assume_a="pos",
                               check_finite=False)
        return np.concatenate([v, a, [tq * (Qj @ v)]])

    def jac(t, y):
        dq, v = y[:nq], y[nq:2 * nq]
        q = qh + dq
        a = rhs(t, y)[nq:2 * nq]
        count[0] -= 1
        Kt, Ct = ch.tangent(q, v, a)
        Minv = np.linalg.inv(ch.mass_matrix(q))
        J = np.zeros((2 * nq + 1, 2 * nq + 1))
        J[:nq, nq:2 * nq] = np.eye(nq)
        J[nq:2 * nq, :nq] = -Minv @ (ch.K + Kt)
        J[nq:2 * nq, nq:2 * nq] = -Minv @ Ct
        J[-1, nq:2 * nq] = tau(t) * Qj
        return J

    duration = ts[-1]
    edges = [0.0] + sorted(b for b in breaks if 0 < b < duration) + [duration]
    y = np.concatenate([q0 - qh, np.zeros(nq), [0.0]])
    Y = [y]
    for a, b in zip(edges[:-1], edges[1:]):
        sel = ts[(ts > a + 1e-12) & (ts <= b + 1e-12)]
        sol = scipy.integrate.solve_ivp(rhs, (a, b), y, method="Radau", rtol=rtol, atol=atol, jac=jac,
                                        dense_output=True)
        if not sol.success:
            raise RuntimeError(sol.message)
        if len(sel):
            Y.extend(sol.sol(sel).T)
        y = sol.y[:, -1]
    return np.array(Y), count[0]


def _hht(ch, q0, Qj, tau, ts, step, alpha):
    """HHT-alpha (Hilber, Hughes, Taylor 1977) with Newton on the exact tangent (kept
    across steps while it converges: the chord method):
    M(q1) a1 + (1 + alpha) F(t1, q1, v1) - alpha F(t0, q0, v0) = 0, F = h + K dq - tau Qj,
    Newmark updates with gamma = 1/2 - alpha, beta = (1 - alpha)^2 / 4."""
    if not -1.0 / 3.0 <= alpha <= 0.0:
        raise ValueError("alpha must be in [-1/3, 0]")
    nq, qh = ch.nq, ch.q_held
    gam, bet = 0.5 - alpha, 0.25 * (1.0 - alpha) ** 2
    h = float(step)
    nsub = max(1, int(round((ts[1] - ts[0]) / h))) if len(ts) > 1 else 1
    h = (ts[1] - ts[0]) / nsub if len(ts) > 1 else h
    dq, v = q0 - qh, np.zeros(nq)
    q = qh + dq
    F0 = -_forces(ch, q, v, dq, Qj, tau(0.0))
    a = np.linalg.solve(ch.mass_matrix(q), -F0)
    work, t = 0.0, 0.0
    out = [np.concatenate([dq, v, [work]])]
    n_eval = 0
    scale = 1e-13
    lu = None
    for k in range(1, len(ts)):
        for _ in range(nsub):
            t1 = t + h
            a1 = a.copy()
            prev = math.inf
            for it in range(40):
                dq1 = dq + h * v + h * h * ((0.5 - bet) * a + bet * a1)
                v1 = v + h * ((1.0 - gam) * a + gam * a1)
                q1 = qh + dq1
                M = ch.mass_matrix(q1)
                F1 = -_forces(ch, q1, v1, dq1, Qj, tau(t1))
                R = M @ a1 + (1.0 + alpha) * F1 - alpha * F0
                n_eval += 1
                if lu is None:
                    # Newton matrix: d(M a1)/dq is not weighted by alpha, the other forces are
                    KM, Kin, Cin = ch.tangent_parts(q1, v1, a1)
                    S = M + (1.0 + alpha) * (gam * h * Cin + bet * h * h * (Kin + ch.K)) + bet * h * h * KM
                    lu = scipy.linalg.lu_factor(S)
                da = scipy.linalg.lu_solve(lu, -R)
                a1 += da
                size = np.max(np.abs(da)) * h * h
                if size <= 1e-13 * max(1.0, np.max(np.abs(dq1))) and it > 0:
                    break
                if it >= 2 and size > 0.1 * prev:
                    lu = None                     # chord too slow: a fresh Jacobian
                prev = size
            else:
                raise RuntimeError(f"HHT Newton did not converge at t = {t1:g} s")
            work += 0.5 * h * (tau(t) * (Qj @ v) + tau(t1) * (Qj @ v1))
            dq, v, a, F0, t = dq1, v1, a1, F1, t1
        out.append(np.concatenate([dq, v, [work]]))
    return np.array(out), n_eval


def extrapolate(values, order: int = 2):
    """Richardson extrapolation of results on meshes n, 2n, 4n, ... (a list of
    arrays of one shape); the error expansion c_p h^p + c_(p+2) h^(p+2) + ... is
    removed term by term starting at p = ``order``.  Returns (best, estimate of its
    error: the change made by the last elimination)."""
    table = [list(values)]
    p = order
    while len(table[-1]) > 1:
        prev = table[-1]
        f = 2.0 ** p
        table.append([(f * prev[i + 1] - prev[i]) / (f - 1.0) for i in range(len(prev) - 1)])
        p += 2
    best = table[-1][-1]
    err = np.abs(best - table[-2][-1]) if len(table) > 1 else np.full_like(best, np.nan)
    return best, err


if __name__ == "__main__":  # pragma: no cover
    import time
    from srms_core import default_model
    from srms_core.exact.eigen import frequencies
    base = default_model()
    for lk, b in (("1-1-1", "fixed"), ("0-1-1", "fixed"), ("0-1-1", "free"), ("1-0-1", "free")):
        arm = base.with_configuration(locked=tuple(c == "1" for c in lk.split("-")), base=b)
        nz = (3 if b == "free" else 0) + lk.count("0")
        ex = frequencies(arm, 4).omega
        res = []
        for n in (8, 16, 32, 64):
            t0 = time.perf_counter()
            w = Chain(arm, n).frequencies()[nz:nz + 4]
            res.append(w)
            print(f"{lk} {b} n={n:3d} rel err {np.array2string(w / ex - 1, precision=2)} "
                  f"[{time.perf_counter() - t0:.3f} s]")
        best, err = extrapolate(res)
        print(f"   extrapolated rel err {np.array2string(best / ex - 1, precision=2)}")
