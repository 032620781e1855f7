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

__all__ = ["ReferenceMethodMixin", "REFERENCE_SOLVERS"]

#: scipy.integrate solvers of the reference method.
REFERENCE_SOLVERS = ("DOP853", "RK45", "Radau", "BDF", "LSODA")
_IMPLICIT = ("Radau", "BDF", "LSODA")
#: A (re)started solver's first step is FIRST_STEP_OMEGA / omega_max (omega_max the highest
#: frequency of the linearised model at the present joint angles): within the stability
#: limit of the explicit solvers (DOP853 on the imaginary axis: about 3.9; RK45: 2.8 ... at
#: about 1 both take their first steps; the error control then lets the step grow).
FIRST_STEP_OMEGA = 0.5


def _scipy_integrate():
    """scipy.integrate, imported when the reference method first runs (0.3-0.4 s of
    the CLI's start-up otherwise)."""
    import scipy.integrate
    return scipy.integrate


class ReferenceMethodMixin:
    """``method='reference'`` of :class:`srms_core.sim.simulator.Simulator`."""

    def _advance_reference(self, t_end, te, samples):
        """scipy's adaptive solvers on y = [q - q_ref, q'], kept alive across calls
        while the inputs are unchanged."""
        m, eq = self._model, self._eq
        nq = m.nq
        qr = self._q_ref()
        breaks, _ = self.drives.breaks()
        sim = self

        def fun(t, y):
            sim.n_rhs += 1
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
            self._solver = None
            return IntegrationError(f"integration failed at t = {t:.6g} s: the mass matrix is singular at a "
                                    f"trial state of {self.reference_solver} ({e})")

        k = 0
        while self.time < t_end - 1e-12 * max(1.0, t_end):
            nb = [b for b in breaks if self.time + 1e-12 < b < t_end]
            stop = min([t_end] + nb)
            solver = self._solver
            if solver is None or getattr(self, "_solver_stop", None) != stop:
                y0 = np.concatenate([self._q - qr, self._v])
                kw = {"jac": jac} if self.reference_solver in _IMPLICIT else {}
                h_last = getattr(solver, "h_abs", None) if solver is not None else None
                kw["first_step"] = min(stop - self.time, h_last or self._stable_first_step())
                try:
                    solver = getattr(_scipy_integrate(), self.reference_solver)(fun, self.time, y0, stop,
                                                                              rtol=self.rtol, atol=self.atol, **kw)
                except np.linalg.LinAlgError as e:
                    raise failed(self.time, e) from None
                self._solver, self._solver_stop = solver, stop
            while solver.t < stop:
                try:
                    message = solver.step()      # an OdeSolver has no .message: step() returns it
                except np.linalg.LinAlgError as e:
                    raise failed(solver.t, e) from None
                if solver.status == "failed":
                    self._solver = None
                    raise IntegrationError(f"integration failed at t = {solver.t:.6g} s: {message}")
                if te is not None and solver.t_old is not None:
                    sol = solver.dense_output()
                    while k < len(te) and te[k] <= solver.t + 1e-12:
                        y = sol(min(te[k], solver.t))
                        samples.append((te[k], qr + y[:nq], y[nq:].copy()))
                        k += 1
            y = solver.y
            self._q, self._v = qr + y[:nq], y[nq:].copy()
            self.time = stop
            if stop < t_end:
                self._solver = None
        self._qdd = eq.acceleration(self.time, self._q, self._v)
        self._a = self._qdd.copy()
        if te is not None:
            while k < len(te):
                samples.append((te[k], self._q.copy(), self._v.copy()))
                k += 1

    def _stable_first_step(self) -> float:
        """FIRST_STEP_OMEGA / omega_max [s], omega_max the highest frequency of the model
        linearised at the present joint angles (cached per configuration and angles)."""
        m = self._model
        theta = self._q[m.layout.theta]
        key = ("omega_max", self._key, tuple(np.round(theta, 2)))
        if key not in self._cache:
            K, M = m.linearise(theta)
            lam = scipy.linalg.eigh(K, M, eigvals_only=True)
            self._cache[key] = float(np.sqrt(max(lam[-1], 1e-300)))
        return FIRST_STEP_OMEGA / self._cache[key]
