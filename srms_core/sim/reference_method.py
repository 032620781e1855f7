"""The reference method of the simulator: scipy's adaptive ``scipy.integrate``
solvers (DOP853 by default) on the first-order form y = [q - q_ref, q'] of
Eq. 27, with ``rtol``/``atol`` on the state, for verification of the
generalised-alpha method (:mod:`srms_core.sim.stepping`).  The implicit solvers get
the analytic Jacobian of :class:`srms_core.sim.equations.Equations`.
"""
from __future__ import annotations

import numpy as np

from .state import IntegrationError

__all__ = ["advance_reference", "REFERENCE_SOLVERS"]

#: scipy.integrate solvers of the reference method.
REFERENCE_SOLVERS = ("DOP853", "RK45", "Radau", "BDF", "LSODA")
_IMPLICIT = ("Radau", "BDF", "LSODA")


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
        return np.concatenate([y[nq:], eq.acceleration(t, qr + y[:nq], y[nq:])])

    def jac(t, y):
        q, qd = qr + y[:nq], y[nq:]
        qdd = eq.acceleration(t, q, qd)
        Kq, Cq, Mq = eq.jacobian(t, q, qd, qdd)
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
