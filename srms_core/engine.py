"""The stepping simulator of the reduced tangent-frame model (Eq. 27).

:class:`Simulator` advances the reduced model of :mod:`srms_core.reduced` with
brakes, drives and time-varying commands::

    sim = Simulator(arm)                       # Craig-Bampton basis, generalised-alpha
    sim.set_locked(0, False)                   # release the shoulder brake (joint index 0..2)
    sim.set_profile(0, "effort", SmoothBangBang(200.0, 50.0))
    series = sim.advance(150.0, np.arange(0.5, 150.01, 0.5))

Model (defaults chosen by agreement with the independent flexible-multibody
reference, ``docs/reproduction.md``):

* basis ``'craig-bampton'``: per link the tip-displacement and tip-rotation
  constraint shapes, the link's clamped-clamped modes below ``max_frequency`` and
  the residual static correction of the others (:mod:`srms_core.link_basis`).
  One basis serves every brake state, so a brake switch keeps the state exactly.
  ``'modes'``: the exact modes of the servo-held configuration (the paper's
  Section 6), ``modes_per_link`` per link, one mode set per brake configuration;
  ``'clamped-free'``: assumed modes;
* ``foreshortening``: the second-order axial shortening of the bent links.

Integration (``method``):

* ``'generalized-alpha'`` (default): implicit, second order, Newton on the
  complete analytic Jacobian (:mod:`srms_core.integrators`), numerical
  dissipation ``rho_inf`` of the modes far above 1/step.  ``step=None``
  (default): the step follows a local error estimate held to ``rtol`` in the
  modal coordinates of the modes below ``max_frequency`` (each to its own
  amplitude; modes above the cut-off are quasi-static, damped at
  ``high_mode_damping``, and do not limit the step), at most ``max_step``;
  ``step=h``: fixed steps.  Samples: a step lands on a lone sample time; denser
  samples come from the quintic Hermite interpolant of the steps.
  On the free base the three Shuttle equations are integrated in their
  conserved form (the joint torques and the damping are internal), so linear
  and angular momentum are exact to the Newton tolerance; interpolated samples
  get the Shuttle velocity that restores them.
* ``'reference'`` (or a scipy method name): scipy's adaptive
  ``scipy.integrate`` solvers (``reference_solver``, default DOP853) with
  ``rtol``/``atol``, for verification.

State readout (:class:`SimState`): joint angles and rates, joint torques, modal
coordinates, the elastic deflection of the payload centre G and of the
end-effector tip relative to the rigid arm at the same joint angles (a vector
(x, y, 0) [m] in the **Shuttle body frame**), the Shuttle pose, energy [J],
linear momentum [kg m/s] and angular momentum [kg m^2/s] about the inertial
origin (the reference position of the shoulder O1).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from . import fast_step
from .inputs import Constant, Profile, Ramp
from .integrators import GeneralizedAlpha, NewtonFailure
from .joints import DriveParams, Drives, carry_over, check_damping_ratio, check_joint, modal_damping_matrix
from .link_basis import DEFAULT_MAX_FREQUENCY, craig_bampton_basis
from .params import ArmModel
from .validation import angles_deg, choice, floats, integer, number
from .yaml_safe import excerpt
from .mode_basis import SHAPE_SOURCES, mode_basis
from .reduced_model import ReducedModel

__all__ = ["SimState", "Simulator", "METHODS", "REFERENCE_SOLVERS", "BASES", "MODE_SETS", "IntegrationError"]

#: Shape bases of the reduced model (see :class:`Simulator`).
BASES = ("craig-bampton", "modes", "clamped-free")
#: Which configuration's exact modes a joint's state selects (basis 'modes').
MODE_SETS = ("held", "brakes")
#: Integration methods.
METHODS = ("generalized-alpha", "reference")
#: scipy.integrate solvers of the reference method.
REFERENCE_SOLVERS = ("DOP853", "RK45", "Radau", "BDF", "LSODA")
_IMPLICIT = ("Radau", "BDF", "LSODA")
#: Default tolerances: generalised-alpha (local error per step of each mode below the
#: cut-off, relative to that mode's amplitude in the energy norm, and absolute in
#: kg^0.5 m/s; calibrated against the flexible-multibody reference,
#: docs/reproduction.md) and scipy's (rtol, atol on the state).
DEFAULT_TOL = {"generalized-alpha": (1e-6, 1e-9), "reference": (1e-9, 1e-12)}
MOMENTUM_ROWS = True
#: Newton tolerance [m, rad] of the free base's momentum-row equations (see _Equations)
FREE_BASE_NEWTON_TOL = 1e-13
#: Joint motion [rad] after which the modes of the error norm are computed anew.
ERROR_MODES_MOVE = 0.001
#: Modes whose amplitude is below this fraction of the largest one do not limit the step.
AMPLITUDE_FLOOR = 1e-2
#: A mode above the cut-off whose amplitude is at least this fraction of the largest one is
#: the motion itself, not the quasi-static response to loads: it limits the step like the kept
#: modes (a joint-spring mode excited alone vibrates at its frequency; in slews and after
#: brakes the modes above the cut-off stay below it and are left to the dissipation)
RESOLVE_FRACTION = 0.5
#: default damping ratio of the modes above the cut-off
HIGH_MODE_DAMPING = 0.01


def _scipy_integrate():
    """scipy.integrate, imported when the reference method first runs (0.3-0.4 s of
    the CLI's start-up otherwise)."""
    import scipy.integrate
    return scipy.integrate


class IntegrationError(RuntimeError):
    """The integration failed (the simulator keeps its last good state)."""


@dataclass
class SimState:
    """A snapshot of the simulation (SI units, radians).

    Attributes
    ----------
    t : float [s]
    theta, theta_dot : ndarray (3,) [rad], [rad/s]
        Joint angles (relative rotations across the joints, incl. spring deflection).
    effort : ndarray (3,) [N m]
        Torque transmitted by each joint: drive torque (unlocked joints) plus the
        joint spring's torque -lambda_j (theta_j - theta_held_j).
    modal, modal_dot : ndarray (k,)
        Elastic coordinates and rates, link 1 first (see ``modal_labels``).
    modal_labels : list[str]
    tip_deflection : ndarray (3,) [m]
        Elastic deflection of the payload centre G relative to the rigid arm at the
        same joint angles, (x, y, 0) in the Shuttle body frame.
    ee_tip_deflection : ndarray (3,) [m]
        The same for the end-effector tip (O3 + L3 along the end effector).
    shuttle_pose : ndarray (3,) [m, m, rad]
    shuttle_velocity : ndarray (3,) [m/s, m/s, rad/s]
    energy, kinetic_energy, potential_energy : float [J]
    linear_momentum : ndarray (2,) [kg m/s]
    angular_momentum : float [kg m^2/s]
        About the inertial origin (O1's reference position).  Fixed base: evaluated
        on first access (130 us each; the readout of long series skips it).
    locked : tuple of 3 bool
    """

    t: float
    theta: np.ndarray
    theta_dot: np.ndarray
    effort: np.ndarray
    modal: np.ndarray
    modal_dot: np.ndarray
    modal_labels: list
    tip_deflection: np.ndarray
    ee_tip_deflection: np.ndarray
    shuttle_pose: np.ndarray
    shuttle_velocity: np.ndarray
    energy: float
    kinetic_energy: float
    potential_energy: float
    locked: tuple
    _momentum: object = field(repr=False, compare=False, default=None)

    def _charges(self):
        if callable(self._momentum):
            P, H = self._momentum()
            self._momentum = (np.asarray(P, float), float(H))
        return self._momentum

    @property
    def linear_momentum(self) -> np.ndarray:
        return self._charges()[0]

    @property
    def angular_momentum(self) -> float:
        return self._charges()[1]


def error_ratio(w, B, nf, nr, q, q_ref, qd, e, atol, rtol, floor_frac, resolve_frac):
    """The local error ``e`` (nq,) against the tolerance in the modal energy norm
    (see Simulator._error_norm); numpy form of ``fast_step.error_ratio``.

    w (nf + nh,) [rad/s]: the kept flexible modes, then those above the cut-off;
    B (nf + nr + nh, nq): their rows of Phi^T M, the nr rigid/mechanism rows in
    between.  Returns max over the modes of |error| / tolerance (1: at tolerance).
    """
    z, zd, ez = B @ (q - q_ref), B @ qd, B @ e
    amp_f = np.hypot(w[:nf] * z[:nf], zd[:nf])                       # sqrt(2 E) of each mode
    amp_h = np.hypot(w[nf:] * z[nf + nr:], zd[nf + nr:])
    top = max(float(amp_f.max(initial=0.0)), float(amp_h.max(initial=0.0)))
    floor = floor_frac * top
    r, size = 0.0, 0.0
    big = amp_h >= resolve_frac * top                                # modes above the cut-off that
    if top > 0.0 and np.any(big):                                    # carry the motion
        r = float(np.max(w[nf:][big] * np.abs(ez[nf + nr:][big]) / (atol + rtol * amp_h[big])))
    if nf:
        sig = amp_f >= floor
        if np.any(sig):
            r = max(r, float(np.max(w[:nf][sig] * np.abs(ez[:nf][sig]) / (atol + rtol * amp_f[sig]))))
        size = float(np.max(amp_f / w[:nf]))
    if nr:
        zr = np.abs(z[nf:nf + nr])
        size = max(size, float(zr.max()))
        r = max(r, float(np.max(np.abs(ez[nf:nf + nr]) / (atol + rtol * np.maximum(zr, floor_frac * size)))))
    return r


class _Equations:
    """R(t, q, q', q'') of one configuration: Lagrange's equations (Eq. 27)
    M q'' + h + K (q - q_held) + C q' - tau(t, theta, theta') = 0.

    Free base: the Shuttle's three equations are the time derivative of the
    conservation of linear and angular momentum (joint torques and damping are
    internal).  They are integrated in their conserved form, C(q) q' = p0, and
    eliminated from the arm's equations (Schur complement), so the Shuttle's
    velocities are exact to the Newton tolerance and its accelerations enter no
    equation (``algebraic`` components: see GeneralizedAlpha.coefficients); Newton
    then takes at least two iterations (``min_iterations``)."""

    def __init__(self, model: ReducedModel, held, drives: Drives, C, locked, p0=None):
        self.m, self.drives, self.C = model, drives, C
        lay = model.layout
        self.th = lay.theta
        self.q_held = np.zeros(model.nq)
        self.q_held[lay.theta] = held
        self.unlocked = ~np.asarray(locked)
        self.free = model.free
        self.p0 = p0
        self.momentum_rows = MOMENTUM_ROWS and self.free
        self.min_iterations = 2 if self.momentum_rows else 1
        self.algebraic = ()          # the Shuttle coordinates keep the method's coefficients (measured: best)
        # the momentum rows hold the Shuttle's velocities: energy is conserved to
        # 1e-7 over 1000 s only if they are solved to rounding (measured)
        self.newton_tol = FREE_BASE_NEWTON_TOL if self.momentum_rows else None
        self.compiled = fast_step.Compiled(self) if (fast_step.AVAILABLE and model._sparse is not None) else None
        self.C_model = C

    def set_high_damping(self, C_high) -> None:
        """Total damping = the model's (modal ratio) + ``C_high`` (the modes above the
        cut-off at the present joint angles; None: none)."""
        C = self.C_model if C_high is None else (C_high if self.C_model is None else self.C_model + C_high)
        self.C = C
        if self.compiled is not None:
            self.compiled.set_damping(C)

    def charges(self, q, M, qd):
        """[P_x, P_y, H] = C(q) q' (free base)."""
        p = M @ qd
        return np.array([p[0], p[1], p[2] + q[0] * p[1] - q[1] * p[0]])

    def residual(self, t, q, qd, qdd):
        m = self.m
        M, F, _, _ = m.inertia(q, qd, qdd, tangent=False)
        R = F + m.K @ (q - self.q_held)
        if self.C is not None:
            R += self.C @ qd
        R[self.th] -= self.drives.torque(t, q[self.th], qd[self.th], self.unlocked)
        if self.momentum_rows:
            # arm rows without the Shuttle accelerations: subtract M_ab M_bb^-1 times the
            # Shuttle's equations (the time derivative of momentum conservation); the
            # Shuttle rows become the conserved momenta themselves
            R[3:] -= M[3:, :3] @ np.linalg.solve(M[:3, :3], R[:3])
            R[:3] = self.charges(q, M, qd) - self.p0
        return R

    def jacobian(self, t, q, qd, qdd):
        m = self.m
        M, F, Kq, Cq = m.inertia(q, qd, qdd, tangent=True)
        Kq = Kq + m.K
        if self.C is not None:
            Cq = Cq + self.C
        _, kth, kd = self.drives.torque_and_gains(t, q[self.th], qd[self.th], self.unlocked)
        th = self.th
        Kq[th, th] -= kth
        Cq[th, th] -= kd
        Mq = M.copy()
        if self.momentum_rows:
            G = M[3:, :3] @ np.linalg.inv(M[:3, :3])    # (the derivative of G itself is left out)
            for A in (Kq, Cq, Mq):
                A[3:] -= G @ A[:3]
            p = M @ qd
            dMv = m.inertia(q, np.zeros(m.nq), qd, tangent=True)[2]     # d(M q')/dq
            rows = np.vstack([dMv[0], dMv[1], dMv[2] + q[0] * dMv[1] - q[1] * dMv[0]])
            rows[2, 0] += p[1]
            rows[2, 1] -= p[0]
            Kq[:3] = rows
            Cq[:3] = np.vstack([M[0], M[1], M[2] + q[0] * M[1] - q[1] * M[0]])
            Mq[:3] = 0.0
        return Kq, Cq, Mq

    def project(self, q, qd):
        """q' with the Shuttle's velocity corrected so that the momenta C(q) q' equal
        p0 (free base; for interpolated samples, whose error is O(h^4))."""
        if not self.free:
            return qd
        M = self.m.mass_matrix(q)
        C = np.vstack([M[0], M[1], M[2] + q[0] * M[1] - q[1] * M[0]])
        out = qd.copy()
        out[:3] += np.linalg.solve(C[:, :3], self.p0 - C @ qd)
        return out

    def acceleration(self, t, q, qd):
        """q'' solving the equations of motion at (t, q, q') (the momentum rows
        become their time derivative: the Shuttle rows of Eq. 27)."""
        m = self.m
        M, F, _, _ = m.inertia(q, qd, np.zeros(m.nq), tangent=False)
        f = -F - m.K @ (q - self.q_held)
        if self.C is not None:
            f -= self.C @ qd
        f[self.th] += self.drives.torque(t, q[self.th], qd[self.th], self.unlocked)
        return scipy.linalg.solve(M, f, assume_a="pos", check_finite=False)


class Simulator:
    """Stepping engine for the reduced model with brakes, drives and time-varying commands.

    Parameters
    ----------
    arm : ArmModel
        Parameters, initial brakes, base and initial joint angles.
    basis : {'craig-bampton', 'modes', 'clamped-free'}
        Link shapes (see the module docstring).
    max_frequency : float > 0 [rad/s]
        Cut-off: fixed-interface link modes below it enter the Craig-Bampton basis,
        and the adaptive step resolves the modes below it (those above are quasi-static).
    modes_per_link : int, 1..40
        Shapes per link of the 'modes' and 'clamped-free' bases.
    foreshortening : bool
        Second-order axial shortening of the links (geometric nonlinearity).
    damping_ratio : float in [0, 1)
        Modal damping ratio of every flexible mode (default 0: conservative).
    high_mode_damping : float in [0, 10]
        Damping ratio given to the modes of the linearisation above ``max_frequency``
        (recomputed as the joints move), so that their vibration, which the basis does
        not represent, dies out instead of ringing on (a brake engaging under load
        excites an 830 Hz joint-spring mode that the undamped generalised-alpha method
        with rho_inf near 1 would carry for ever); their quasi-static deflection is kept.
        Default 0.01: measured on the 2000 N m slew against the reference, peak -0.97 %,
        RMS error 1.0 % of the peak (0: +0.6 %, 6.1 %; 1: -2.1 %, 10 %).
    method : {'generalized-alpha', 'reference'} or one of REFERENCE_SOLVERS
    step : float [s], optional
        Fixed step of the generalised-alpha method (None: error-controlled).
    rho_inf : float in [0, 1]
        Spectral radius of the generalised-alpha method at infinite frequency.
    rtol, atol : float, optional
        Tolerances (defaults in :data:`DEFAULT_TOL`).
    max_step : float [s]
        Largest adaptive step.
    reference_solver : one of REFERENCE_SOLVERS
    drive_params : DriveParams, optional
    modes_at_deg : 3 floats [deg], optional
        Joint angles of the mode sets ('modes' basis) and of the linearisation that
        defines the modal damping and the error norm (default: the arm's).
    mode_set : {'held', 'brakes'}
        'modes' basis: 'held' lets a joint under a rate or position servo take the
        locked configuration's modes.
    source : {'poly', 'exact', 'clamped-free'}, tol : float
        Shape representation of the 'modes' basis (polynomial tolerance, Section 6.2).
    """

    def __init__(self, arm: ArmModel, *, basis: str = "craig-bampton",
                 max_frequency: float = DEFAULT_MAX_FREQUENCY, modes_per_link: int = 1,
                 foreshortening: bool = True, damping_ratio: float = 0.0, method: str = "generalized-alpha",
                 step: float | None = None, rho_inf: float = 0.98, rtol: float | None = None,
                 atol: float | None = None, max_step: float = 0.1, reference_solver: str = "DOP853",
                 drive_params: DriveParams | None = None, modes_at_deg=None, mode_set: str = "held",
                 source: str = "poly", tol: float = 1e-3, high_mode_damping: float = HIGH_MODE_DAMPING):
        if not isinstance(arm, ArmModel):
            raise ValueError(f"arm must be an srms_core.ArmModel, got {type(arm).__name__}")
        choice("basis", basis, BASES)
        modes_per_link = integer("modes_per_link", modes_per_link, 1, 40)
        if method in REFERENCE_SOLVERS:
            method, reference_solver = "reference", method
        choice("method", method, METHODS + REFERENCE_SOLVERS)
        choice("reference_solver", reference_solver, REFERENCE_SOLVERS)
        choice("source", source, SHAPE_SOURCES)
        choice("mode_set", mode_set, MODE_SETS)
        if not isinstance(foreshortening, (bool, np.bool_)):
            raise ValueError(f"foreshortening must be a boolean, got {foreshortening!r}")
        self.arm = arm
        self.basis_kind = basis
        self.max_frequency = number("max_frequency", max_frequency, 0.0, 1e9, low_open=True, unit="rad/s")
        self.modes_per_link = int(modes_per_link)
        self.foreshortening = bool(foreshortening)
        self.damping_ratio = check_damping_ratio(damping_ratio)
        self.high_mode_damping = number("high_mode_damping", high_mode_damping, 0.0, 10.0, unit="1")
        self.method = method
        self.reference_solver = reference_solver
        r0, a0 = DEFAULT_TOL[method]
        self.rtol = number("rtol", r0 if rtol is None else rtol, 0.0, 0.1, low_open=True, unit="1")
        self.atol = number("atol", a0 if atol is None else atol, 0.0, 1.0, low_open=True, unit="state units")
        self.step = None if step is None else number("step", step, 0.0, 10.0, low_open=True, unit="s")
        self.max_step = number("max_step", max_step, 0.0, 10.0, low_open=True, unit="s")
        self.integrator = GeneralizedAlpha(rho_inf)
        self.mode_set = mode_set
        self.source, self.tol = source, tol
        self.modes_at_deg = angles_deg("modes_at_deg", arm.theta_deg if modes_at_deg is None else modes_at_deg)
        self.drives = Drives(drive_params)
        self._cache: dict = {}
        self._bases: dict = {}
        self._key = None
        self.n_rhs = 0
        self.n_steps = 0
        self.n_rejected = 0
        self.reset()

    # -- configuration ----------------------------------------------------------------------
    def _mode_set_locked(self, locked) -> tuple:
        if self.basis_kind != "modes" or self.mode_set == "brakes":
            return tuple(locked) if self.basis_kind == "modes" else ()
        return tuple(bool(b) or self.drives.mode[j] in ("velocity", "position") for j, b in enumerate(locked))

    def _basis(self, ms_locked):
        if ms_locked not in self._bases:
            if self.basis_kind == "craig-bampton":
                b = craig_bampton_basis(self.arm, self.max_frequency)
            else:
                src = "clamped-free" if self.basis_kind == "clamped-free" else self.source
                ms_arm = self.arm.with_configuration(locked=ms_locked or self.arm.locked,
                                                     theta_deg=self.modes_at_deg)
                b = mode_basis(ms_arm, self.modes_per_link, src, self.tol)
            self._bases[ms_locked] = b
        return self._bases[ms_locked]

    def _config(self, key):
        """(ReducedModel, damping matrix or None, modal analysis) of a key (brakes,
        mode-set brakes), cached."""
        if key not in self._cache:
            locked, ms_locked = key
            model = ReducedModel(self.arm.with_configuration(locked=locked), self._basis(ms_locked),
                                 foreshortening=self.foreshortening)
            theta = np.radians(self.modes_at_deg)
            C = modal_damping_matrix(model, self.damping_ratio, theta)
            self._cache[key] = (model, C)
        return self._cache[key]

    def _error_modes(self, theta=None):
        """(omega (f,), B (k, nq), f, theta): the modes below the cut-off of the
        linearisation at the joint angles ``theta`` [rad] (default the present
        ones), with joints under a rate or position servo held by their brake
        stiffness (a stiff servo holds the joint: its fast pole is not a vibration
        to resolve).  B = Phi^T M maps a change of q to the M-orthonormal modal
        coordinates (kg^0.5 m), flexible rows first.  Recomputed when the joints
        have moved by ERROR_MODES_MOVE since (a mode set of other angles would let
        the modes above the cut-off leak into the error of those below)."""
        if theta is None:
            theta = self._q[self._model.layout.theta]
        theta = np.round(np.asarray(theta, dtype=float) / ERROR_MODES_MOVE) * ERROR_MODES_MOVE
        servo = tuple(not self._locked[j] and self.drives.mode[j] in ("velocity", "position") for j in range(3))
        key = ("error", self._key, servo, tuple(theta))
        if key not in self._cache:
            m = self._model
            K0, M = m.linearise(theta)
            K = K0.copy()
            th = m.layout.theta
            lk = np.asarray(self.arm.values["joints.locked_stiffness"], float)
            for j in range(3):
                if servo[j]:
                    K[th[j], th[j]] += lk[j] - m.lam[j]
            w, B = _modes(K, M)
            keep = w < self.max_frequency
            flex = keep & (w > 1e-3)
            high = ~keep
            # modes above the cut-off: damped at the ratio high_mode_damping (their quasi-static
            # deflection is kept; their vibration, which the basis does not represent, is not)
            # (of the equations themselves: a servo-driven joint is free there, so that its
            # slewing, a mechanism mode, is not damped)
            wd, Bd = (w, B) if not any(servo) else _modes(K0, M)
            hd = wd >= self.max_frequency
            C_high = None
            if self.high_mode_damping > 0.0 and np.any(hd):
                C_high = (Bd[hd].T * (2.0 * self.high_mode_damping * wd[hd])) @ Bd[hd]
                C_high = 0.5 * (C_high + C_high.T)
                C_high[:m.layout.nb, :] = 0.0
                C_high[:, :m.layout.nb] = 0.0
            if len(self._cache) > 4096:                        # bounded: long slews revisit few angles
                self._cache = {k: v for k, v in self._cache.items() if k[0] != "error"}
            # rows: kept flexible modes, kept rigid/mechanism modes, then the modes above the
            # cut-off (only their amplitude is used: it sets the floor of the tolerances)
            self._cache[key] = (np.concatenate([w[flex], w[high]]), np.vstack([B[flex], B[keep & ~flex], B[high]]),
                                (int(np.count_nonzero(flex)), int(np.count_nonzero(keep & ~flex))), theta, C_high)
        return self._cache[key]

    def _install(self, key, q, qd):
        """Make configuration ``key`` current with the state (q, q')."""
        self._key = key
        self._locked = key[0]
        self._model, self._C = self._config(key)
        m = self._model
        self._q = np.array(q, dtype=float)
        self._v = np.array(qd, dtype=float)
        p0 = None
        if m.free:
            M = m.mass_matrix(self._q)
            p = M @ self._v
            p0 = np.array([p[0], p[1], p[2] + self._q[0] * p[1] - self._q[1] * p[0]])
        self._eq = _Equations(m, self._held, self.drives, self._C, self._locked, p0)
        self._restart()

    def _restart(self):
        """Consistent accelerations at the current state (after any change of the
        equations: the generalised-alpha history starts afresh)."""
        self._modal = self._error_modes()
        self._eq.set_high_damping(self._modal[4])
        self._qdd = self._eq.acceleration(self.time, self._q, self._v)
        self._a = self._qdd.copy()
        self.integrator.reset_jacobian()
        self._solver = None

    def _switch(self, locked: tuple) -> None:
        key = (tuple(locked), self._mode_set_locked(locked))
        if key == self._key:
            self._eq = _Equations(self._model, self._held, self.drives, self._C, self._locked, self._eq.p0)
            self._restart()
            return
        old = self._model
        q, qd = self._q, self._v
        new = self._config(key)[0]
        if new.basis is not old.basis:
            q, qd = carry_over(old, new, q, qd)
        self._install(key, q, qd)

    @property
    def model(self) -> ReducedModel:
        """The reduced model of the current brake configuration."""
        return self._model

    @property
    def locked(self) -> tuple:
        """Current brake states (3 bool, True = locked)."""
        return self._locked

    @property
    def mode_set_locked(self) -> tuple:
        """Brake states of the configuration whose exact modes are in use ('modes' basis)."""
        return self._key[1] if self.basis_kind == "modes" else self._locked

    @property
    def modal_labels(self) -> list:
        """Names of the elastic coordinates, link 1 first."""
        return list(self._model.basis.labels)

    def settings(self) -> dict:
        """The model and integration settings (JSON-ready, for reports)."""
        return {"basis": self.basis_kind, "max_frequency_rad_s": self.max_frequency,
                "modes_per_link": self.modes_per_link if self.basis_kind != "craig-bampton" else None,
                "modal_labels": self.modal_labels, "foreshortening": self.foreshortening,
                "damping_ratio": self.damping_ratio, "high_mode_damping": self.high_mode_damping,
                "method": self.method,
                "reference_solver": self.reference_solver if self.method == "reference" else None,
                "step_s": self.step, "max_step_s": self.max_step, "rho_inf": self.integrator.rho_inf,
                "rtol": self.rtol, "atol": self.atol}

    def statistics(self) -> dict:
        """Work done so far: steps, rejected steps, right-hand sides / Newton residuals, Jacobians."""
        return {"steps": int(self.n_steps), "rejected_steps": int(self.n_rejected),
                "rhs_evaluations": int(self.n_rhs), "jacobians": int(self.integrator.n_jacobians)}

    def reset(self) -> None:
        """Back to t = 0: the arm's brakes and joint angles, at rest, undeformed,
        drives off ('none')."""
        for j in range(3):
            self.drives.set_command(j, "none")
        self.time = 0.0
        locked = tuple(bool(b) for b in self.arm.locked)
        key = (locked, self._mode_set_locked(locked))
        model = self._config(key)[0]
        self._held = np.array(self.arm.theta, dtype=float)
        self._install(key, model.q_reference(self.arm.theta), np.zeros(model.nq))

    # -- inputs -----------------------------------------------------------------------------
    def set_locked(self, j, locked) -> None:
        """Apply (``locked=True``) or release joint ``j``'s brake (j in 0..2).

        Applying holds the current joint angle.  With the Craig-Bampton basis the
        state carries over exactly; with the 'modes' basis the elastic state is
        projected onto the new mode set (:func:`srms_core.joints.carry_over`)."""
        j = check_joint(j)
        if not isinstance(locked, (bool, np.bool_)):
            raise ValueError(f"locked must be a boolean (True = brake on), got {locked!r}")
        new = list(self._locked)
        new[j] = bool(locked)
        if tuple(new) == self._locked:
            return
        if locked:
            self._held[j] = self._q[self._model.layout.theta[j]]
        self._switch(tuple(new))

    def set_command(self, j, mode: str, value: float = 0.0, ramp: float = 0.0) -> None:
        """Drive command of joint ``j`` (0..2): ``mode`` 'effort' [N m], 'velocity'
        [rad/s], 'position' [rad] or 'none'. ValueError beyond the limits of
        :class:`srms_core.joints.DriveParams`. ``ramp`` [s] > 0 with an unchanged
        mode: the setpoint moves linearly from its present value to ``value`` over
        ``ramp`` seconds (first-order hold; no restart of the integrator)."""
        self.set_commands([(j, mode, value)], ramp)

    def set_commands(self, commands, ramp: float = 0.0) -> None:
        """Several commands [(j, mode, value)] at once, all or nothing (every one is
        checked before any is applied); see :meth:`set_command`."""
        checked = [self.drives.check(j, mode, value) for j, mode, value in commands]
        ramp = number("ramp", ramp, 0.0, unit="s")
        changed = mode_changed = jump = False
        for j, mode, value in checked:
            same = self.drives.mode[j] == mode
            prof = self.drives.profile[j]
            if same and prof(math.inf) == value and (mode == "none" or prof(self.time) == value
                                                     or isinstance(prof, Ramp)):
                continue                                  # unchanged target: the integrator goes on
            changed = True
            if same and ramp > 0 and mode != "none":
                self.drives.profile[j] = Ramp(prof(self.time), value, self.time, self.time + ramp)
            else:
                mode_changed |= not same
                jump = True
                self.drives.mode[j] = mode
                self.drives.profile[j] = Constant(value)
        if changed:
            self._inputs_changed(mode_changed, jump)

    def check_command(self, j, mode: str, value: float = 0.0) -> None:
        """ValueError unless the command is within the drive limits (nothing applied)."""
        self.drives.check(j, mode, value)

    def set_step(self, step=None, max_step=None) -> None:
        """Fixed step [s] of the generalised-alpha method (None: adaptive) and the
        largest adaptive step [s]; takes effect at the next step."""
        self.step = None if step is None else number("step", step, 0.0, 10.0, low_open=True, unit="s")
        if max_step is not None:
            self.max_step = number("max_step", max_step, 0.0, 10.0, low_open=True, unit="s")
        self._h = None

    def set_profile(self, j, mode: str, profile: Profile) -> None:
        """A time-varying setpoint (:mod:`srms_core.inputs`) for joint ``j``."""
        old = self.drives.mode[check_joint(j)]
        self.drives.set_profile(j, mode, profile)
        self._inputs_changed(old != mode)

    def _inputs_changed(self, mode_changed: bool, jump: bool = True) -> None:
        """After new commands: a drive mode change may change the mode set ('modes'
        basis) and always the Jacobian; a jump of a setpoint restarts the
        acceleration history; a ramp (continuous) needs neither."""
        if mode_changed and self.basis_kind == "modes":
            self._switch(self._locked)
            return
        self._eq.drives = self.drives
        self._solver = None
        if mode_changed:
            self._restart()
        elif jump:
            self._qdd = self._eq.acceleration(self.time, self._q, self._v)
            self._a = self._qdd.copy()

    def set_modal(self, values, rates=None) -> None:
        """Set the elastic coordinates (k,) (and rates (k,), default unchanged), link 1 first."""
        m = self._model
        k = m.n_modal
        idx = np.concatenate([m.layout.eta1, m.layout.eta2])
        for name, v in (("modal values", values), ("modal rates", rates)):
            if v is None:
                continue
            if floats(v, (k,)) is None:
                raise ValueError(f"{name} must be {k} finite numbers ({', '.join(m.basis.labels)}), "
                                 f"got {excerpt(v)}")
        q, qd = self._q.copy(), self._v.copy()
        q[idx] = floats(values, (k,))
        if rates is not None:
            qd[idx] = floats(rates, (k,))
        self._install(self._key, q, qd)

    def excite_mode(self, amplitude: float, mode: int = 0) -> None:
        """Displace the arm (at rest) along flexible mode ``mode`` (0-based) of the
        linearised model (Eq. 28) at the current joint angles; ``amplitude`` is the
        coordinate of the mass-normalised eigenvector [kg^0.5 m], signed as the exact
        modes are (a positive amplitude moves the payload centre along +n3)."""
        amplitude = number("amplitude", amplitude, unit="kg^0.5 m")
        m = self._model
        K, M = m.linearise(self._q[m.layout.theta])
        lam, V = scipy.linalg.eigh(K, M)
        k = m.n_near_zero()
        mode = integer("mode", mode, 0, len(lam) - k - 1)
        v = V[:, k + mode]
        # the exact modes' sign convention (srms_core.modes): the payload centre moves along
        # +n3, the normal of the end effector
        a3 = float(m.g3 @ self._q)
        if np.array([-math.sin(a3), math.cos(a3)]) @ (m.point_jacobian(self._q, "G") @ v) < 0.0:
            v = -v
        self._install(self._key, self._q + amplitude * v, np.zeros(m.nq))

    def set_static_load(self, force) -> None:
        """Start from rest in the static deflection under a force (2,) [N] at the
        payload centre G, given in the Shuttle frame (x along the Shuttle axis).

        The Shuttle is held while the load acts (on the free base the deflection is
        the one relative to the Shuttle); every joint must be locked or held by a
        position servo (an unlocked joint has no static equilibrium)."""
        f = floats(force, (2,))
        if f is None:
            raise ValueError(f"static load must be 2 finite numbers (FX, FY) [N], got {excerpt(force)}")
        free = [j + 1 for j in range(3) if not self._locked[j] and self.drives.mode[j] != "position"]
        if free:
            raise ValueError(f"static load: joint(s) {free} are released without a position servo; "
                             f"lock them first (no static equilibrium)")
        m, eq = self._model, self._eq
        q = self._q.copy()
        phi = q[2] if m.free else 0.0
        c, s = math.cos(phi), math.sin(phi)
        F = np.array([c * f[0] - s * f[1], s * f[0] + c * f[1]])        # inertial frame
        keep = np.arange(m.layout.nb, m.nq)                             # Shuttle held
        zero = np.zeros(m.nq)
        for _ in range(50):
            Jg = m.point_jacobian(q, "G")
            R = m.K @ (q - eq.q_held) - Jg.T @ F
            R[m.layout.theta] -= self.drives.torque(self.time, q[m.layout.theta], zero[m.layout.theta],
                                                    eq.unlocked)
            _, kth, _ = self.drives.torque_and_gains(self.time, q[m.layout.theta], zero[m.layout.theta],
                                                     eq.unlocked)
            Kt = m.K - m.point_hessian_force(q, "G", F)
            Kt[m.layout.theta, m.layout.theta] -= kth
            dq = np.zeros(m.nq)
            dq[keep] = np.linalg.solve(Kt[np.ix_(keep, keep)], -R[keep])
            q += dq
            if np.max(np.abs(dq)) < 1e-14 * max(1.0, np.max(np.abs(q))):
                break
        else:
            raise ValueError(f"static load {list(f)} N: no equilibrium found (load too large?)")
        self._install(self._key, q, np.zeros(m.nq))

    # -- integration --------------------------------------------------------------------------
    def advance(self, dt: float, sample_times=None):
        """Integrate ``dt`` seconds with the present inputs.

        Parameters
        ----------
        dt : float >= 0 [s]
        sample_times : array_like, optional
            Increasing times in (t, t + dt] [s] at which to return states.

        Returns
        -------
        list[SimState] at ``sample_times``, or None.
        """
        dt = number("dt", dt, 0.0, unit="s")
        t0, t1 = self.time, self.time + float(dt)
        te = None
        if sample_times is not None:
            te = floats(sample_times)
            te = None if te is None else np.atleast_1d(te)
            tol_t = 1e-9 * max(1.0, abs(t1))
            if te is None or te.ndim != 1 or np.any(te <= t0 - tol_t) \
                    or np.any(te > t1 + tol_t) or np.any(np.diff(te) < 0):
                raise ValueError(f"sample_times must be increasing times in ({t0:g}, {t1:g}] s, "
                                 f"got {excerpt(sample_times)}")
            te = np.clip(te, t0, t1)
        if dt == 0:
            return None if te is None else [self.state() for _ in te]
        samples = [] if te is not None else None
        if self.method == "reference":
            self._advance_reference(t1, te, samples)
        else:
            self._advance_alpha(t1, te, samples)
        if samples is None:
            return None
        return self._states(np.array([s[0] for s in samples]), np.array([s[1] for s in samples]),
                            np.array([s[2] for s in samples]))

    def _error_norm(self, e, q, qd):
        """The local error against the tolerance, per mode below the cut-off, in the
        energy norm: a flexible mode's error omega_k |e_k| (kg^0.5 m/s) is held to
        atol + rtol times its own amplitude sqrt(omega_k^2 z_k^2 + z_k'^2) (the square
        root of twice its energy), so every mode that matters keeps its own phase;
        modes whose amplitude is below AMPLITUDE_FLOOR of the largest one (of all
        modes, those above the cut-off included) are left to the integrator's
        dissipation, as the modes above the cut-off are, unless one of those holds at
        least RESOLVE_FRACTION of the largest amplitude (then it is the motion: held to
        the same tolerance).  Rigid-body and mechanism modes: |e_k| against
        atol + rtol |z_k|."""
        theta = q[self._model.layout.theta]
        if np.max(np.abs(theta - self._modal[3])) > ERROR_MODES_MOVE:
            self._modal = self._error_modes(theta)
            self._eq.set_high_damping(self._modal[4])
        w, B, (nf, nr), _, _ = self._modal
        ratio = fast_step.error_ratio if self._eq.compiled is not None else error_ratio
        return ratio(w, B, nf, nr, q, self._q_ref(), qd, e, self.atol, self.rtol, AMPLITUDE_FLOOR,
                     RESOLVE_FRACTION)

    def _servo_mask(self):
        """Coordinates under a rate or position servo (boolean, (nq,))."""
        mask = np.zeros(self._model.nq, dtype=bool)
        th = self._model.layout.theta
        for j in range(3):
            mask[th[j]] = not self._locked[j] and self.drives.mode[j] in ("velocity", "position")
        return mask

    def _q_ref(self):
        """The model's rest coordinates at the held angles (cached: read every step)."""
        key = (id(self._model), tuple(np.asarray(self._held, dtype=float).ravel()))
        if getattr(self, "_q_ref_key", None) != key:
            self._q_ref_key, self._q_ref_value = key, self._model.q_reference(self._held)
        return self._q_ref_value

    def _advance_alpha(self, t_end, te, samples):
        ga, eq = self.integrator, self._eq
        breaks, jumps = self.drives.breaks()
        fixed = self.step is not None
        h = self.step if fixed else getattr(self, "_h", None) or self._initial_step()
        k = 0
        while self.time < t_end - 1e-12 * max(1.0, t_end):
            t = self.time
            nb = [b for b in breaks if t + 1e-12 < b < t_end]
            stop = min([t_end] + nb)
            if te is not None and k < len(te) and not fixed and te[k] < t + h and \
                    (k + 1 >= len(te) or te[k + 1] >= t + h):
                stop = min(stop, max(te[k], t + 1e-9))   # one sample in this step: land on it
            hh = min(h, stop - t)
            if stop - t - hh < 1e-9 * hh:
                hh = stop - t
            t_eval = t + hh
            at_jump = any(abs(t_eval - b) <= 1e-9 * max(1.0, b) for b in jumps)
            t_force = t_eval - 1e-9 * max(1.0, t_eval) if at_jump else t_eval
            sys_t = _AtTime(eq, t_force)
            try:
                try:
                    r = ga.step(sys_t, t, self._q, self._v, self._qdd, self._a, hh)
                except NewtonFailure:
                    r = ga.step_damped(sys_t, t, self._q, self._v, self._qdd, self._a, hh)
                    ga.reset_jacobian()
            except NewtonFailure as e:
                # a stiff transient (a saturating servo, a torque step): smaller steps; a fixed
                # step is covered by error-controlled substeps that end on its own end time
                if fixed:
                    self.n_rejected += 1
                    n_before = len(samples) if samples is not None else 0
                    step, self.step, self._h = self.step, None, 0.25 * hh
                    sub = None if te is None else te[k:][te[k:] <= t + hh + 1e-12 * max(1.0, t + hh)]
                    try:
                        self._advance_alpha(t + hh, sub, samples)
                    finally:
                        self.step = step
                    if samples is not None:
                        k += len(samples) - n_before
                    continue
                if hh > 1e-6:
                    h = 0.25 * hh
                    self.n_rejected += 1
                    continue
                raise IntegrationError(str(e)) from None
            if self.step is None:
                err = self._error_norm(ga.error_estimate(hh, self._qdd, r.qdd), r.q, r.qd)
                fac = 0.9 * err ** (-1.0 / 3.0) if err > 0 else 2.0
                if err > 1.0:
                    h = hh * max(0.2, fac)
                    self.n_rejected += 1
                    continue
                cand = min(self.max_step, hh * min(2.0, max(0.3, fac)))
                if hh < h:                               # a step clipped at a break or the end
                    h = min(h, cand) if fac < 1.0 else h
                elif not 0.9 <= fac <= 1.25:             # hysteresis: keep h and the Newton matrix
                    h = cand
            q0, v0, a0 = self._q, self._v, self._qdd
            self._q, self._v, self._qdd, self._a = r.q, r.qd, r.qdd, r.a
            self.time = t_eval if stop - t_eval > 1e-12 else stop
            self.n_steps += 1
            self.n_rhs += r.iterations
            if te is not None:
                while k < len(te) and te[k] <= self.time + 1e-12:
                    s = (te[k] - t) / hh
                    qs, vs = _hermite(q0, v0, a0, self._q, self._v, self._qdd, hh, min(max(s, 0.0), 1.0),
                                      self._servo_mask())
                    if eq.momentum_rows and 0.0 < s < 1.0:
                        vs = eq.project(qs, vs)
                    samples.append((te[k], qs, vs))
                    k += 1
            if at_jump:
                self._qdd = eq.acceleration(self.time, self._q, self._v)
                self._a = self._qdd.copy()
                ga.reset_jacobian()
        if self.step is None:
            self._h = h
        if te is not None:
            while k < len(te):
                samples.append((te[k], self._q.copy(), self._v.copy()))
                k += 1

    def _initial_step(self):
        w, _, (nf, _), _, _ = self._modal
        return min(self.max_step, 0.02 / float(np.max(w[:nf]))) if nf else self.max_step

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

        k = 0
        while self.time < t_end - 1e-12 * max(1.0, t_end):
            nb = [b for b in breaks if self.time + 1e-12 < b < t_end]
            stop = min([t_end] + nb)
            solver = self._solver
            if solver is None or getattr(self, "_solver_stop", None) != stop:
                y0 = np.concatenate([self._q - qr, self._v])
                kw = {"jac": jac} if self.reference_solver in _IMPLICIT else {}
                solver = getattr(_scipy_integrate(), self.reference_solver)(fun, self.time, y0, stop,
                                                                          rtol=self.rtol, atol=self.atol, **kw)
                self._solver, self._solver_stop = solver, stop
            while solver.t < stop:
                message = solver.step()          # an OdeSolver has no .message: step() returns it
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

    # -- readout ----------------------------------------------------------------------------
    def state(self) -> SimState:
        """The current :class:`SimState`."""
        return self._states(np.array([self.time]), self._q[None], self._v[None])[0]

    def _states(self, ts, Q, V) -> list:
        """SimStates at times ts (n,) with coordinates Q, V (n, nq), vectorised."""
        m, eq = self._model, self._eq
        lay = m.layout
        arm = self.arm
        TH, THD = Q[:, lay.theta], V[:, lay.theta]
        unlocked = eq.unlocked
        tau = np.array([self.drives.torque(t, th, thd, unlocked) for t, th, thd in zip(ts, TH, THD)])
        tau -= m.lam * (TH - self._held)
        kin = m.kinematics(Q)
        if m.free:
            phi = Q[:, 2]
            pose, vel = Q[:, :3], V[:, :3]
        else:
            phi = np.zeros(len(ts))
            pose = np.tile([arm.dy, 0.0, 0.0], (len(ts), 1))
            vel = np.zeros((len(ts), 3))
        c, s = np.cos(phi), np.sin(phi)

        def body(v):
            return np.column_stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], np.zeros(len(ts))])

        tipG = body(kin["G"] - kin["G_rigid"])
        tipE = body(kin["ee"] - kin["ee_rigid"])
        idx = np.concatenate([lay.eta1, lay.eta2])
        out = []
        labels = list(m.basis.labels)
        for i in range(len(ts)):
            q, qd = Q[i], V[i]
            M = m.mass_matrix(q)
            T = 0.5 * qd @ M @ qd
            dth = q[lay.theta] - self._held
            Vp = 0.5 * dth @ (m.lam * dth) + 0.5 * q[lay.eta1] @ m.i1.K @ q[lay.eta1] \
                + 0.5 * q[lay.eta2] @ m.i2.K @ q[lay.eta2]
            if m.free:
                ch = eq.charges(q, M, qd)
                mom = (ch[:2], float(ch[2]))
            else:
                mom = functools.partial(m.momentum, q.copy(), qd.copy())
            out.append(SimState(
                t=float(ts[i]), theta=TH[i].copy(), theta_dot=THD[i].copy(), effort=tau[i],
                modal=q[idx].copy(), modal_dot=qd[idx].copy(), modal_labels=labels,
                tip_deflection=tipG[i], ee_tip_deflection=tipE[i], shuttle_pose=pose[i].copy(),
                shuttle_velocity=vel[i].copy(), energy=float(T + Vp), kinetic_energy=float(T),
                potential_energy=float(Vp), locked=self._locked, _momentum=mom))
        return out


class _AtTime:
    """The equations with the inputs evaluated at a fixed time (the left limit at a jump)."""

    def __init__(self, eq, t):
        self.eq, self.t = eq, t
        self.min_iterations = eq.min_iterations
        self.algebraic = eq.algebraic
        self.newton_tol = eq.newton_tol
        self.compiled = eq.compiled

    def residual(self, t, q, qd, qdd):
        return self.eq.residual(self.t, q, qd, qdd)

    def jacobian(self, t, q, qd, qdd):
        return self.eq.jacobian(self.t, q, qd, qdd)


def _modes(K, M):
    """(omega (n,) [rad/s], Phi^T M (n, n)) of the pencil (K, M)."""
    lam, Phi = scipy.linalg.eigh(K, M)
    return np.sqrt(np.clip(lam, 0.0, None)), Phi.T @ M


def _hermite(q0, v0, a0, q1, v1, a1, h, s, cubic=None):
    """(q, q') at s in [0, 1] of a step of size h: the quintic Hermite interpolant
    of (q, q', q'') at both ends (error O(h^6): the readout of energies between
    steps is as exact as the steps), and the cubic one of (q, q') for the
    components in the boolean mask ``cubic`` (joints under a stiff servo, whose
    accelerations alternate from step to step)."""
    s2 = s * s
    s3 = s2 * s
    s4, s5 = s3 * s, s3 * s2
    q = (1 - 10 * s3 + 15 * s4 - 6 * s5) * q0 + (10 * s3 - 15 * s4 + 6 * s5) * q1 \
        + h * ((s - 6 * s3 + 8 * s4 - 3 * s5) * v0 + (-4 * s3 + 7 * s4 - 3 * s5) * v1) \
        + h * h * ((0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5) * a0 + (0.5 * s3 - s4 + 0.5 * s5) * a1)
    v = (-30 * s2 + 60 * s3 - 30 * s4) * (q0 - q1) / h \
        + (1 - 18 * s2 + 32 * s3 - 15 * s4) * v0 + (-12 * s2 + 28 * s3 - 15 * s4) * v1 \
        + h * ((s - 4.5 * s2 + 6 * s3 - 2.5 * s4) * a0 + (1.5 * s2 - 4 * s3 + 2.5 * s4) * a1)
    if cubic is not None and np.any(cubic):
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        d00, d10, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, 3 * s2 - 2 * s
        q[cubic] = (h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1)[cubic]
        v[cubic] = (d00 * (q0 - q1) / h + d10 * v0 + d11 * v1)[cubic]
    return q, v
