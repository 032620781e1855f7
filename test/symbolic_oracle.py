"""Independent symbolic reference of the reduced tangent-frame model (sympy.physics.mechanics).

The planar two-link arm of the paper (J. Sound Vib. 307 (2007) 265-279, Section 6,
Lagrange's equations Eq. 27) with one assumed mode per link, derived from first
principles by ``sympy.physics.mechanics.LagrangesMethod``.  No ``srms_core`` code is
used: the caller passes the parameters as plain numbers [SI] and the two shape
polynomials as coefficient lists (ascending powers of x [m]); every shape integral
(mass, stiffness, shortening, tip values and slopes) is computed here by sympy, in
exact rational arithmetic, from the kinetic and potential energy densities along
each link.  So a wrong shape integral, velocity Jacobian or Christoffel term of the
project's fast path (which is checked elsewhere against a second evaluation that
shares its shape integrals) shows here.

Model (the tangent-frame formulation of Section 6.3)
-----------------------------------------------------
Frames: N inertial; S the Shuttle (rotated by phi; fixed base S = N); A1 = S rotated
by theta1 (tangent to link 1 at its root); A2 = A1 rotated by theta2 + phi1'(L1) eta1
(tangent to link 2 at its root: the tip tangent of link 1 turned by joint 2);
A3 = A2 rotated by theta3 + phi2'(L2) eta2 (end effector and payload).

Points: CM_S = (X, Y) (fixed base: CM_S at (dy, 0), O1 at the origin);
O1 = CM_S - dy S.x; link i's material point x in [0, L_i]:
r_i(x) = O_i + x A_i.x + phi_i(x) eta_i A_i.y (transverse deflection
w_i = phi_i eta_i in the root tangent frame, phi_i(0) = phi_i'(0) = 0);
O2 = r_1(L1), O3 = r_2(L2); payload centre G = O3 + (L3 + a) A3.x (rigid massless
end effector).  With ``foreshortening`` the tip of each link is moved back along its
root tangent by the second-order axial shortening of an inextensible bent link,
s_i = 1/2 int_0^L_i w_i'^2 dx: O_{i+1} = O_i + (L_i - s_i) A_i.x + w_i(L_i) A_i.y; the
links' own mass points are not shortened (the project's choice, see
``srms_core.reduced.tangent_model.ReducedModel``).

Energies (Eq. 27):
T = sum_i m_i/2 int_0^L_i |r_i'(x)|^2 dx + 1/2 Mp |G'|^2 + 1/2 Ip alpha3'^2
    + 1/2 Ms |CM_S'|^2 + 1/2 Is phi'^2 + 1/2 sum_j Ig_j theta_j'^2,
V = sum_i EI_i/2 int_0^L_i w_i''^2 dx + 1/2 sum_j lambda_j (theta_j - held_j)^2.
Joint torque tau_j acts as +tau_j on the output body of joint j (frame A_j, A3 for
the payload) and -tau_j on its input body (the Shuttle; the tip cross-section of
link j - 1, rotated by phi'(L) eta from its root tangent); fixed base: the
reaction on the ground does no work.  LagrangesMethod forms their generalised
forces from the angular velocities of these frames.

Coordinates, in this order: free base q = [X, Y, phi, theta1, theta2, theta3, eta1,
eta2]; fixed base q = [theta1, theta2, theta3, eta1, eta2] (SI: m, rad; eta per unit
of the shape).  Results: M(q) and forcing(q, q', held, tau) with M q'' = forcing,
the bias h = forcing(q, 0) - forcing(q, q') and the stiffness d^2 V / dq^2.
LagrangesMethod works in the coordinates beta = P q that replace theta2, theta3 by the
frame rotations beta2 = theta2 + phi1'(L1) eta1, beta3 = theta3 + phi2'(L2) eta2
(smaller expressions: the free base's derivation takes 15 s instead of 19 s); P is
constant, so the results in q are P^T M_beta P and P^T forcing_beta, exactly.
"""
from __future__ import annotations

import functools

import numpy as np
import sympy as sp
from sympy.physics import mechanics as me

__all__ = ["SymbolicArm", "symbolic_arm", "PARAMETERS"]

#: the parameters the oracle reads [SI]; lam and Ig are 3-tuples (joints 1..3)
PARAMETERS = ("L1", "m1", "EI1", "L2", "m2", "EI2", "L3", "a", "Mp", "Ip", "Ms", "Is", "dy", "lam", "Ig")


def _exact(v) -> sp.Rational:
    """The binary value of a float, exactly."""
    return sp.Rational(float(v))


def _integral(expr, x, L):
    """int_0^L expr dx of a polynomial in x (coefficients any expressions), by sympy."""
    P = sp.Poly(sp.expand(expr), x)
    Pi = P.integrate()
    return sp.expand(Pi.as_expr().subs(x, L))


class SymbolicArm:
    """The arm's Lagrange equations, derived once, lambdified for evaluation.

    Parameters
    ----------
    params : mapping
        The :data:`PARAMETERS` [SI]: lengths L1, L2, L3, a [m]; masses per length
        m1, m2 [kg/m]; flexural rigidities EI1, EI2 [N m^2]; Mp, Ms [kg]; Ip, Is
        [kg m^2]; dy [m]; lam (3,) joint stiffnesses [N m/rad]; Ig (3,) gear
        inertias [kg m^2] (0 for a locked joint).
    shape1, shape2 : sequences of float
        Coefficients of phi_1, phi_2 in ascending powers of x [m].
    free : bool
        Free-floating Shuttle (else fixed base).
    foreshortening : bool
        Move each link's tip inward by s_i (see the module docstring).
    """

    def __init__(self, params, shape1, shape2, free: bool, foreshortening: bool):
        p = {k: (tuple(_exact(v) for v in params[k]) if k in ("lam", "Ig") else _exact(params[k]))
             for k in PARAMETERS}
        x = sp.Symbol("x", real=True)
        phis = [sum(_exact(c) * x**k for k, c in enumerate(s)) for s in (shape1, shape2)]
        L = (p["L1"], p["L2"])
        slope = [sp.diff(ph, x).subs(x, Li) for ph, Li in zip(phis, L)]      # phi_i'(L_i)
        eta = me.dynamicsymbols("eta1:3")
        # Lagrange's equations are derived in the coordinates P q in which the frame
        # rotations are single coordinates: beta1 = theta1, beta2 = theta2 + phi1'(L1) eta1,
        # beta3 = theta3 + phi2'(L2) eta2 (smaller expressions); P is constant, so
        # M_q = P^T M_beta P and forcing_q = P^T forcing_beta exactly.
        beta = me.dynamicsymbols("beta1:4")
        th = [beta[0], beta[1] - slope[0] * eta[0], beta[2] - slope[1] * eta[1]]   # the joint angles
        base = list(me.dynamicsymbols("X Y phi")) if free else []
        q = base + list(beta) + list(eta)
        nb = len(base)
        P = sp.eye(len(q))
        P[nb + 1, nb + 3], P[nb + 2, nb + 4] = slope
        self._P = np.array(P.evalf(30).tolist(), dtype=float)
        t = me.dynamicsymbols._t
        qd = [qi.diff(t) for qi in q]
        held = sp.symbols("held1:4", real=True)
        N = me.ReferenceFrame("N")
        O = me.Point("O")
        O.set_vel(N, 0)
        bodies = []
        if free:
            X, Y, ph = base
            S = N.orientnew("S", "Axis", [ph, N.z])
            CMS = O.locatenew("CMS", X * N.x + Y * N.y)
            CMS.set_vel(N, CMS.pos_from(O).dt(N))
            shuttle = me.RigidBody("Shuttle", CMS, S, p["Ms"], (me.inertia(S, 0, 0, p["Is"]), CMS))
            bodies.append(shuttle)
            r_O1 = CMS.pos_from(O) - p["dy"] * S.x
        else:
            S = N
            r_O1 = 0 * N.x
        m = (p["m1"], p["m2"])
        EI = (p["EI1"], p["EI2"])
        T_links, V = 0, 0
        frames, tips, root = [], [], r_O1
        prev = S
        self.shape_integrals = []
        for i in range(2):
            ph_i, dph_i, ddph_i = phis[i], sp.diff(phis[i], x), sp.diff(phis[i], x, 2)
            A = prev.orientnew(f"A{i + 1}", "Axis", [beta[i], prev.z])
            frames.append(A)
            r = root + x * A.x + ph_i * eta[i] * A.y
            v = r.dt(N)
            T_links += m[i] / 2 * _integral(v.dot(v), x, L[i])
            k_i = _integral(ddph_i**2, x, L[i])                 # int phi'' ^2 dx
            V += EI[i] / 2 * k_i * eta[i]**2
            d_i = _integral(dph_i**2, x, L[i])                  # int phi' ^2 dx
            tips.append(slope[i] * eta[i])                          # elastic rotation of the tip
            self.shape_integrals.append({"K": EI[i] * k_i, "D": d_i, "tip": ph_i.subs(x, L[i]),
                                         "tip_slope": dph_i.subs(x, L[i])})
            s_i = sp.Rational(1, 2) * d_i * eta[i]**2 if foreshortening else 0
            root = root + (L[i] - s_i) * A.x + ph_i.subs(x, L[i]) * eta[i] * A.y
            prev = A
        A3 = prev.orientnew("A3", "Axis", [beta[2], prev.z])
        G = O.locatenew("G", root + (p["L3"] + p["a"]) * A3.x)
        G.set_vel(N, G.pos_from(O).dt(N))
        payload = me.RigidBody("Payload", G, A3, p["Mp"], (me.inertia(A3, 0, 0, p["Ip"]), G))
        bodies.append(payload)
        T = T_links + sum(b.kinetic_energy(N) for b in bodies)
        T += sum(sp.Rational(1, 2) * p["Ig"][j] * th[j].diff(t)**2 for j in range(3))
        V += sum(sp.Rational(1, 2) * p["lam"][j] * (th[j] - held[j])**2 for j in range(3))
        # joint torques tau_j, equal and opposite on the two bodies joint j connects: the
        # output frame A_j and the input (Shuttle / the tip cross-section of link j - 1)
        tau = sp.symbols("tau1:4", real=True)
        B = [S] + [frames[i].orientnew(f"B{i + 1}", "Axis", [tips[i], frames[i].z]) for i in range(2)]
        loads = [(f, s * tau[j] * f.z) for j, f_out in enumerate(frames + [A3]) for f, s in ((f_out, 1), (B[j], -1))
                 if f is not N]
        lm = me.LagrangesMethod(T - V, q, forcelist=loads, frame=N)
        lm.form_lagranges_equations()
        Mq, Fq = lm.mass_matrix, lm.forcing
        # plain symbols for evaluation (velocities first: they contain the coordinates)
        qs = sp.symbols(f"q0:{len(q)}", real=True)
        us = sp.symbols(f"u0:{len(q)}", real=True)
        sub = dict(zip(qd, us)) | dict(zip(q, qs))
        Mq, Fq = me.msubs(Mq, sub), me.msubs(Fq, sub)
        Kq = sp.hessian(me.msubs(V, sub), qs)
        self.nq = len(q)
        self.names = [str(s.func) for s in base] + ["theta1", "theta2", "theta3", "eta1", "eta2"]
        self._M = sp.lambdify([qs], Mq, "numpy", cse=True)
        self._F = sp.lambdify([qs, us, held, tau], Fq, "numpy", cse=True)
        # h = forcing at rest - forcing, symbolically (the spring and torque terms cancel exactly)
        hq = Fq.xreplace(dict.fromkeys(us, 0)) - Fq
        self._h = sp.lambdify([qs, us, held, tau], hq, "numpy", cse=True)
        self._K = sp.lambdify([qs, held], Kq, "numpy", cse=True)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) (nq, nq) [kg, kg m, kg m^2, ...]: T = 1/2 q'^T M q'."""
        P = self._P
        return P.T @ np.array(self._M(P @ np.asarray(q, float)), dtype=float) @ P

    def forcing(self, q, qd, held, tau=(0.0, 0.0, 0.0)) -> np.ndarray:
        """forcing (nq,) with M q'' = forcing: -h - dV/dq (springs about ``held`` (3,)
        [rad]) + the generalised forces of the joint torques ``tau`` (3,) [N m];
        N on X, Y, N m on the angles, J per unit on eta."""
        P = self._P
        return P.T @ np.array(self._F(P @ np.asarray(q, float), P @ np.asarray(qd, float), np.asarray(held, float),
                                      np.asarray(tau, float)), dtype=float).reshape(-1)

    def bias(self, q, qd) -> np.ndarray:
        """h(q, q') (nq,): the velocity terms of d/dt dT/dq' - dT/dq = M q'' + h."""
        z = np.zeros(3)
        P = self._P
        return P.T @ np.array(self._h(P @ np.asarray(q, float), P @ np.asarray(qd, float), z, z),
                              dtype=float).reshape(-1)

    def stiffness(self) -> np.ndarray:
        """d^2 V / dq^2 (nq, nq) (V is quadratic: constant)."""
        return self._P.T @ np.array(self._K(np.zeros(self.nq), np.zeros(3)), dtype=float) @ self._P


@functools.lru_cache(maxsize=None)
def _cached(items, shape1, shape2, free, foreshortening):
    return SymbolicArm(dict(items), shape1, shape2, free, foreshortening)


def symbolic_arm(params, shape1, shape2, free: bool, foreshortening: bool = False) -> SymbolicArm:
    """:class:`SymbolicArm`, derived once per set of arguments (cached in the module)."""
    items = tuple(sorted((k, tuple(map(float, params[k])) if k in ("lam", "Ig") else float(params[k]))
                         for k in PARAMETERS))
    return _cached(items, tuple(map(float, shape1)), tuple(map(float, shape2)), bool(free), bool(foreshortening))
