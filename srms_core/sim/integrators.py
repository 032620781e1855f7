"""Implicit time integration of second-order mechanical systems: the
generalised-alpha method (Chung and Hulbert, J. Appl. Mech. 60 (1993) 371) in
the form of Arnold and Brüls (Multibody Syst. Dyn. 18 (2007) 185), which
enforces the equations of motion R(t, q, q', q'') = 0 at every step end and keeps
second-order accuracy for configuration-dependent mass matrices.

With spectral radius ``rho_inf`` at infinite frequency (1: no numerical
dissipation, the trapezoidal rule; smaller: stiff modes far above 1/step are
damped out, their quasi-static deflection kept), the coefficients are

    alpha_m = (2 rho - 1) / (rho + 1),  alpha_f = rho / (rho + 1),
    gamma = 1/2 - alpha_m + alpha_f,    beta = (gamma + 1/2)^2 / 4,

and one step from t to t + h updates the algorithmic acceleration a and

    (1 - alpha_m) a1 + alpha_m a0 = (1 - alpha_f) q''1 + alpha_f q''0,
    q1 = q0 + h q'0 + h^2 ((1/2 - beta) a0 + beta a1),
    q'1 = q'0 + h ((1 - gamma) a0 + gamma a1),
    R(t + h, q1, q'1, q''1) = 0,

solved for q''1 by Newton's method on the complete Jacobian
S = dR/dq'' + gamma' h dR/dq' + beta' h^2 dR/dq (gamma' = gamma (1 - alpha_f) /
(1 - alpha_m), beta' likewise).  The step is fixed (:meth:`GeneralizedAlpha.step`
with the caller's h: the ROS node's integration step) or chosen by the caller
from :meth:`GeneralizedAlpha.error_estimate`, the local truncation error of q,
(beta + (alpha_m - alpha_f)/2 - 1/6) h^2 (q''1 - q''0).

The system is any object with

    ``residual(t, q, qd, qdd) -> R (n,)`` and
    ``jacobian(t, q, qd, qdd) -> (dR/dq, dR/dqd, dR/dqdd)``, each (n, n),

and optionally ``min_iterations`` (Newton iterations before the convergence test
may stop; above 1, for constraint rows such as the free base's momentum rows, every
step iterates until its correction is below the tolerance, without the rate-based
early stop) and ``newton_tol``
(a tolerance of its own).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.linalg.lapack import dgetrf, dgetrs

from ..model.validation import number

__all__ = ["GeneralizedAlpha", "StepResult", "NewtonFailure"]


class NewtonFailure(RuntimeError):
    """Newton's method did not converge within the iteration limit."""


@dataclass
class StepResult:
    """State at the end of one step: q, q', q'' (true acceleration), a (algorithmic
    acceleration), the Newton iterations used and whether the Jacobian was refreshed."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    a: np.ndarray
    iterations: int
    jacobian_updates: int


class GeneralizedAlpha:
    """Generalised-alpha integrator (see the module docstring).

    Parameters
    ----------
    rho_inf : float in [0, 1]
        Spectral radius at infinite frequency.
    newton_tol : float > 0
        Convergence: every displacement correction beta' h^2 |dq''| and every
        velocity correction times the step, gamma' h^2 |dq''|, below ``newton_tol``
        times max(1, |q|) (q in m, rad).
    max_iterations : int
        Newton iterations per step before the Jacobian is refreshed once, and
        again before :class:`NewtonFailure`.
    """

    #: steps between two measurements of the convergence rate (at least two iterations)
    CHECK_EVERY = 16
    #: a chord iteration contracting slower than this gets a fresh Jacobian (with 12 iterations
    #: per Jacobian: fewer Jacobians and damped-Newton fallbacks than a stricter rate with
    #: fewer iterations, docs/simulator-notes.md)
    REFRESH_RATE = 0.1
    #: corrections that stop decreasing below ROUNDOFF * newton_tol are rounding: converged
    ROUNDOFF = 100.0

    def __init__(self, rho_inf: float = 0.9, newton_tol: float = 1e-11, max_iterations: int = 12):
        self.rho_inf = number("rho_inf", rho_inf, 0.0, 1.0, unit="1")
        r = self.rho_inf
        self.alpha_m = (2.0 * r - 1.0) / (r + 1.0)
        self.alpha_f = r / (r + 1.0)
        self.gamma = 0.5 - self.alpha_m + self.alpha_f
        self.beta = 0.25 * (self.gamma + 0.5) ** 2
        k = (1.0 - self.alpha_f) / (1.0 - self.alpha_m)
        self._beta_p, self._gamma_p = self.beta * k, self.gamma * k
        #: coefficient of h^2 (q''1 - q''0) in the local truncation error of q
        self.error_coefficient = self.beta + 0.5 * (self.alpha_m - self.alpha_f) - 1.0 / 6.0
        self.newton_tol = float(newton_tol)
        self.max_iterations = int(max_iterations)
        self._jac = None         # (dR/dq, dR/dq', dR/dq'') of the last evaluation
        self._lu = None          # (factorisation, h) of the last Newton matrix
        self._theta = 1.0        # observed convergence rate (1: unknown, iterate until small)
        self._checked = 0        # steps since the rate was last measured
        self.n_residuals = 0
        self.n_jacobians = 0

    def coefficients(self, n: int) -> tuple:
        """(alpha_m, alpha_f, beta, gamma) as vectors (n,) of the method's values (vectors:
        the compiled iteration takes them per component)."""
        if getattr(self, "_coef_key", None) != n:
            am, af = np.full(n, self.alpha_m), np.full(n, self.alpha_f)
            bet, gam = np.full(n, self.beta), np.full(n, self.gamma)
            self._coef_key, self._coef = n, (am, af, bet, gam)
        return self._coef

    def reset_jacobian(self) -> None:
        """Forget the stored Jacobian (after the equations changed)."""
        self._jac = None
        self._lu = None
        self._theta = 1.0

    def chord(self) -> tuple:
        """The chord iteration's state: (stored Jacobian (dR/dq, dR/dq', dR/dq'') or None,
        Newton matrix factors ((LU, pivots), h) or None, convergence rate, steps since it was
        measured); :meth:`set_chord` puts one back (the compiled step loop,
        :mod:`srms_core.sim.compiled_loop`, works on a copy)."""
        return self._jac, self._lu, self._theta, self._checked

    def set_chord(self, lu, theta: float, checked: int, stale: bool = False) -> None:
        """Take the factors ``lu`` ((LU, pivots), h) (None: keep the stored ones), the rate and
        the step count of a chord iteration done elsewhere; ``stale``: evaluate the Jacobian
        afresh at the next step."""
        if lu is not None:
            self._lu = lu
        self._theta, self._checked = float(theta), int(checked)
        if stale:
            self._jac = None

    def restore_chord(self, saved) -> None:
        """Put back a state of :meth:`chord` as it was (after a side computation)."""
        self._jac, self._lu, self._theta, self._checked = saved

    def newton_matrix(self, system, t, q, qd, qdd, h, fresh: bool = True):
        """LU factors of S = dR/dq'' + gamma' h dR/dq' + beta' h^2 dR/dq, with the
        Jacobian evaluated at (t, q, q', q'') (``fresh``) or the stored one."""
        if fresh or self._jac is None:
            self._jac = system.jacobian(t, q, qd, qdd)
            self.n_jacobians += 1
        Kq, Cq, Mq = self._jac
        am, af, bet, gam = self.coefficients(len(q))
        k = (1.0 - af) / (1.0 - am)
        S = Mq + Cq * (gam * k * h) + Kq * (bet * k * h * h)       # columns scaled per component
        lu, piv, info = dgetrf(S)
        if info != 0:
            raise NewtonFailure(f"singular Newton matrix at t = {t:.6g} s (h = {h:g} s)")
        self._lu = ((np.ascontiguousarray(lu), np.ascontiguousarray(piv, dtype=np.int64)), h)
        return self._lu[0]

    def step(self, system, t, q, qd, qdd, a, h) -> StepResult:
        """One step of size h [s] from t with (q, q', q'', a); see the module docstring.

        The Jacobian of an earlier step is reused while Newton converges (the chord
        method; a new h only refactors S); it is evaluated afresh after
        :meth:`reset_jacobian` or when an iteration stalls.
        """
        t1 = t + h
        comp = getattr(system, "compiled", None)
        if comp is not None:
            return self._step_compiled(system, comp, t1, q, qd, qdd, a, h)
        am, af, bet, gam = self.coefficients(len(q))
        k = (1.0 - af) / (1.0 - am)
        base_q = q + h * qd + (h * h * (0.5 - bet)) * a
        base_v = qd + (h * (1.0 - gam)) * a
        a_hist = (af * qdd - am * a) / (1.0 - am)
        scale = np.maximum(k * bet, k * gam) * h * h / np.maximum(1.0, np.abs(q))   # relative to |q| > 1
        x = qdd.copy()                                   # predictor: constant acceleration
        updates = 0
        lu = None
        if self._jac is not None:                        # chord: the Jacobian of an earlier step
            lu = self._lu[0] if self._lu is not None and self._lu[1] == h else \
                self.newton_matrix(system, t1, q, qd, qdd, h, fresh=False)
        it = 0
        prev = math.inf
        theta = self._theta                             # convergence rate of the chord iteration
        min_it = getattr(system, "min_iterations", 1)
        tol = getattr(system, "newton_tol", None) or self.newton_tol
        while True:
            a1 = a_hist + k * x
            q1 = base_q + (h * h * bet) * a1
            v1 = base_v + (h * gam) * a1
            R = system.residual(t1, q1, v1, x)
            self.n_residuals += 1
            if lu is None:
                lu = self.newton_matrix(system, t1, q1, v1, x, h)
                updates += 1
            dx, info = dgetrs(lu[0], lu[1].astype(np.int32), -R)
            x = x + dx
            it += 1
            size = float(np.max(scale * np.abs(dx)))
            if not math.isfinite(size):
                raise NewtonFailure(f"Newton iteration diverged at t = {t1:.6g} s")
            if it == 2 and prev > self.ROUNDOFF * tol:  # the chord's contraction (a ratio of
                theta = self._theta = max(size / prev, 1e-8)      # rounding errors is no rate)
                self._checked = 0
            # stop when the remaining error of the iterate, size theta / (1 - theta), is below
            # the tolerance (Hairer and Wanner's criterion, with the rate of the last measured
            # iterations); the rate is measured again at least every CHECK_EVERY steps
            if it >= min_it and (size <= tol or (min_it == 1 and theta < 0.5 and size * theta / (1.0 - theta) <= tol
                                                 and (it >= 2 or self._checked < self.CHECK_EVERY))):
                break
            if it >= 2 and size >= prev and size <= self.ROUNDOFF * tol:
                break                                   # no progress at the level of rounding
            if it >= self.max_iterations or (it >= 2 and theta > self.REFRESH_RATE):
                if updates >= 2 or it >= 3 * self.max_iterations:
                    raise NewtonFailure(f"Newton iteration did not converge at t = {t1:.6g} s "
                                        f"(correction {size:.3g} after {it} iterations)")
                lu = None                               # refresh the Jacobian at the current iterate
            prev = size
        self._checked += 1
        if self._theta > self.REFRESH_RATE and updates == 0 and it >= 2:
            self._jac = None                            # slow chord: a fresh Jacobian next step
            # (not after a one-iteration step: at rest the rate is never measured)
        a1 = a_hist + k * x
        q1 = base_q + (h * h * bet) * a1
        v1 = base_v + (h * gam) * a1
        return StepResult(q1, v1, x, a1, it, updates)

    def step_damped(self, system, t, q, qd, qdd, a, h, max_iterations: int = 40) -> StepResult:
        """The same step by a damped Newton method (fresh Jacobian every iteration,
        step length halved until the natural monotonicity test of Deuflhard holds:
        |S^-1 R(x + l dx)| < |S^-1 R(x)|); the fallback for steps where the plain
        iteration cycles, e.g. across the knee of a saturating servo.

        Converged when the full Newton correction |S^-1 R(x)| (scaled as in :meth:`step`)
        is below the tolerance, not the shortened one of a line search; a line search
        that runs out (step length below 1/64) raises :class:`NewtonFailure`, so that the
        caller takes a smaller step."""
        t1 = t + h
        am, af, bet, gam = self.coefficients(len(q))
        k = (1.0 - af) / (1.0 - am)
        base_q = q + h * qd + (h * h * (0.5 - bet)) * a
        base_v = qd + (h * (1.0 - gam)) * a
        a_hist = (af * qdd - am * a) / (1.0 - am)
        scale = np.maximum(k * bet, k * gam) * h * h / np.maximum(1.0, np.abs(q))
        tol = getattr(system, "newton_tol", None) or self.newton_tol

        def state(x):
            a1 = a_hist + k * x
            return base_q + (h * h * bet) * a1, base_v + (h * gam) * a1, a1

        x = qdd.copy()
        for it in range(1, max_iterations + 1):
            q1, v1, _ = state(x)
            R = system.residual(t1, q1, v1, x)
            lu = self.newton_matrix(system, t1, q1, v1, x, h)
            dx, _ = dgetrs(lu[0], lu[1].astype(np.int32), -R)
            base = float(np.max(scale * np.abs(dx)))
            if not math.isfinite(base):
                break
            if base <= tol:                             # the full correction: converged
                x = x + dx
                q1, v1, a1 = state(x)
                return StepResult(q1, v1, x, a1, it, it)
            lam = 1.0
            while True:
                xn = x + lam * dx
                qn, vn, _ = state(xn)
                dn, _ = dgetrs(lu[0], lu[1].astype(np.int32), -system.residual(t1, qn, vn, xn))
                self.n_residuals += 1
                if float(np.max(scale * np.abs(dn))) < (1.0 - 0.5 * lam) * base:
                    break
                lam *= 0.5
                if lam <= 1.0 / 64:                      # tried 1, 1/2, ..., 1/32
                    raise NewtonFailure(f"damped Newton iteration: the line search ran out at t = {t1:.6g} s "
                                        f"(correction {base:.3g} after {it} iterations)")
            x = xn
        raise NewtonFailure(f"damped Newton iteration did not converge at t = {t1:.6g} s")

    def _step_compiled(self, system, comp, t1, q, qd, qdd, a, h) -> StepResult:
        """The same iteration in one compiled call (srms_core.sim.fast_step)."""
        min_it = getattr(system, "min_iterations", 1)
        t_in = getattr(system, "t", t1)
        if self._jac is None:
            lu = None
        elif self._lu is not None and self._lu[1] == h:
            lu = self._lu[0]
        else:
            lu = self.newton_matrix(system, t1, q, qd, qdd, h, fresh=False)
        updates, its = 0, 0
        for attempt in range(3):
            if lu is None:
                # a fresh Jacobian at the predictor (constant acceleration)
                am, af, bet, gam = self.coefficients(len(q))
                k = (1.0 - af) / (1.0 - am)
                a1 = (af * qdd - am * a) / (1.0 - am) + k * qdd
                q1 = q + h * qd + h * h * ((0.5 - bet) * a + bet * a1)
                v1 = qd + h * ((1.0 - gam) * a + gam * a1)
                lu = self.newton_matrix(system, t1, q1, v1, qdd, h)
                updates += 1
            early = self._checked < self.CHECK_EVERY
            control = (getattr(system, "newton_tol", None) or self.newton_tol, self.ROUNDOFF, self.max_iterations,
                       min_it, self._theta, early, self.REFRESH_RATE)
            out, it, status, theta, measured = comp.newton(q, qd, qdd, a, h, t_in, self.coefficients(len(q)), lu,
                                                           control)
            self.n_residuals += it
            its += it
            if status == 2:
                break
            if measured:
                self._checked = 0
            self._theta = theta
            if status == 0:
                self._checked += 1
                if theta > self.REFRESH_RATE and updates == 0 and it >= 2:
                    self._jac = None
                return StepResult(out[0], out[1], out[2], out[3], its, updates)
            if updates >= 2:
                break
            lu = None
        raise NewtonFailure(f"Newton iteration did not converge at t = {t1:.6g} s (after {its} iterations)")

    def error_estimate(self, h, qdd0, qdd1) -> np.ndarray:
        """Local truncation error of q over a step of size h [s] (same units as q)."""
        return (self.error_coefficient * h * h) * (qdd1 - qdd0)
