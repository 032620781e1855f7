"""The reference method of the simulator: scipy's adaptive ``scipy.integrate``
solvers (DOP853 by default) on the first-order form y = [q - q_ref, q'] of
Eq. 27, with ``rtol``/``atol`` on the state, for verification of the
generalised-alpha method (:mod:`srms_core.sim.stepping`).  The implicit solvers get
the analytic Jacobian of :class:`srms_core.sim.equations.Equations` (of Eq. 27 itself:
on the free base the momentum-row form the generalised-alpha method solves has a
singular dR/dq'', which made Radau fail at t = 0).

The model is stiff (the locked joint springs and the link shapes above the cut-off:
omega_max about 7.4e3-1.1e4 rad/s), so an explicit solver (DOP853, RK45) creeps along its
stability limit (h omega_max about 2 on the elbow slews).  Two guards:

* every (re)start of a solver, at a profile's break or an advance to a new stop, gets a
  first step within that limit (:data:`FIRST_STEP_OMEGA`): scipy's own guess ignores
  the stiffness (0.03-0.04 s, h omega_max about 250 on the released-elbow slews), and its
  trial stages went to modal amplitudes of 1e4 m and rates of 1e10, where M(q) is singular;
* a trial state at which M(q) is not positive definite (far from any solution: the mass
  matrix of every physical state is) yields an infinite derivative, so the solver rejects
  the step and shrinks it, instead of the LinAlgError ending the run.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from .state import IntegrationError

__all__ = ["advance_reference", "REFERENCE_SOLVERS"]

#: scipy.integrate solvers of the reference method.
REFERENCE_SOLVERS = ("DOP853", "RK45", "Radau", "BDF", "LSODA")
_IMPLICIT = ("Radau", "BDF", "LSODA")
#: A (re)started solver's first step is FIRST_STEP_OMEGA / omega_max (omega_max the highest
#: frequency of the linearised model at the present joint angles): within the stability
#: limit of the explicit solvers (DOP853 on the imaginary axis: about 3.9; RK45: 2.8 ... at
#: about 1 both take their first steps; the error control then lets the step grow).
FIRST_STEP_OMEGA = 0.5


def _scipy_integrate():
    """scipy.integrate, imported when the reference method first runs (a large part of
    the CLI's start-up otherwise: docs/simulator-notes.md)."""
    import scipy.integrate
    return scipy.integrate


def advance_reference(st, drives, settings, t_end, te, samples):
    """``method='reference'`` of :class:`srms_core.sim.simulator.Simulator`: the state
    ``st`` (:class:`srms_core.sim.state.SimulatorState`) advanced to ``t_end`` by scipy's
    adaptive solver ``settings.reference_solver`` on y = [q - q_ref, q'], kept alive across
    calls while the inputs are unchanged; the samples at the times ``te`` appended to
    ``samples`` as (t, q, q')."""
    m, eq = st.model, st.eq
    nq = m.nq
    qr = st.q_ref()
    breaks, _ = drives.breaks()

    def fun(t, y):
        st.n_rhs += 1
        try:
            return np.concatenate([y[nq:], eq.acceleration(t, qr + y[:nq], y[nq:])])
        except (np.linalg.LinAlgError, ValueError):
            # M(q) not positive definite: a trial state far off; infinite -> rejected step
            return np.full(2 * nq, np.inf)

    def jac(t, y):
        q, qd = qr + y[:nq], y[nq:]
        qdd = eq.acceleration(t, q, qd)
        Kq, Cq, Mq = eq.jacobian(t, q, qd, qdd, conserved=False)
        Minv = np.linalg.inv(Mq)
        J = np.zeros((2 * nq, 2 * nq))
        J[:nq, nq:] = np.eye(nq)
        J[nq:, :nq] = -Minv @ Kq
        J[nq:, nq:] = -Minv @ Cq
        return J

    def failed(t, e):
        # a trial state far off (an explicit solver's step on a stiff problem) whose mass
        # matrix is singular: the integration failed, the simulator keeps its state
        st.solver = None
        return IntegrationError(f"integration failed at t = {t:.6g} s: the mass matrix is singular at a "
                                f"trial state of {settings.reference_solver} ({e})")

    k = 0
    while st.time < t_end - 1e-12 * max(1.0, t_end):
        nb = [b for b in breaks if st.time + 1e-12 < b < t_end]
        stop = min([t_end] + nb)
        solver = st.solver
        if solver is None or st.solver_stop != stop:
            y0 = np.concatenate([st.q - qr, st.v])
            kw = {"jac": jac} if settings.reference_solver in _IMPLICIT else {}
            h_last = getattr(solver, "h_abs", None) if solver is not None else None
            kw["first_step"] = min(stop - st.time, h_last or _stable_first_step(st))
            method = getattr(_scipy_integrate(), settings.reference_solver)
            try:
                solver = method(fun, st.time, y0, stop, rtol=settings.rtol, atol=settings.atol, **kw)
            except np.linalg.LinAlgError as e:
                raise failed(st.time, e) from None
            st.solver, st.solver_stop = solver, stop
        while solver.t < stop:
            try:
                message = solver.step()      # an OdeSolver has no .message: step() returns it
            except np.linalg.LinAlgError as e:
                raise failed(solver.t, e) from None
            if solver.status == "failed":
                st.solver = None
                raise IntegrationError(f"integration failed at t = {solver.t:.6g} s: {message}")
            if te is not None and solver.t_old is not None:
                sol = solver.dense_output()
                while k < len(te) and te[k] <= solver.t + 1e-12:
                    y = sol(min(te[k], solver.t))
                    samples.append((te[k], qr + y[:nq], y[nq:].copy()))
                    k += 1
        y = solver.y
        st.q, st.v = qr + y[:nq], y[nq:].copy()
        st.time = stop
        if stop < t_end:
            st.solver = None
    st.qdd = eq.acceleration(st.time, st.q, st.v)
    st.a = st.qdd.copy()
    if te is not None:
        while k < len(te):
            samples.append((te[k], st.q.copy(), st.v.copy()))
            k += 1


def _stable_first_step(st) -> float:
    """FIRST_STEP_OMEGA / omega_max [s], omega_max the highest frequency of the model
    linearised at the present joint angles (cached per configuration and angles)."""
    m = st.model
    theta = st.q[m.layout.theta]
    key = (st.key, tuple(np.round(theta, 2)))
    if key not in st.omega_max:
        K, M = m.linearise(theta)
        lam = scipy.linalg.eigh(K, M, eigvals_only=True)
        st.omega_max[key] = float(np.sqrt(max(lam[-1], 1e-300)))
    return FIRST_STEP_OMEGA / st.omega_max[key]
