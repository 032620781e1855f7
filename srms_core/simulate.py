"""Stepping simulator of the reduced tangent-frame model (Eq. 27), slew scenarios
and JSON-ready time series.

:class:`Simulator` integrates the equations of motion of
:class:`srms_core.reduced.ReducedModel` with the adaptive solvers of
scipy.integrate (the OdeSolver classes behind solve_ivp, ``rtol``/``atol``) over
intervals with held inputs, which is what the ROS simulator node needs::

    sim = Simulator(arm, modes_per_link=1, damping_ratio=0.0, rtol=1e-9, atol=1e-12)
    sim.set_locked(1, False)              # release the elbow brake (joint index 0..2)
    sim.set_command(1, "velocity", 1e-3)  # rate servo, rad/s
    sim.advance(0.05)                     # s
    st = sim.state()

State readout (:class:`SimState`): joint angles and rates, joint torques, modal
coordinates, the elastic deflection of the payload centre G and of the
end-effector tip relative to the rigid arm at the same joint angles (a vector
(x, y, 0) [m] in the **Shuttle body frame**: x along the Shuttle axis, y in the
arm plane, z = 0 out of it), the Shuttle pose, total energy [J], linear momentum
[kg m/s] and angular momentum [kg m^2/s] about the inertial origin (the
reference position of the shoulder O1).

The integration method is selectable: ``'DOP853'`` (default; explicit, no
numerical damping, for verification and conservation checks), ``'RK45'``,
``'Radau'``, ``'BDF'``, ``'LSODA'`` (implicit ones get an analytic Jacobian).

Speed.  The tangent-frame model with one mode per link keeps stiff modes: link
modes far above the slew dynamics and Section 6.3's "artificial" ones (e.g. 73,
301 and 759 rad/s for 1-1-1 on the free base).  Undamped, every adaptive method
must resolve them once excited (Radau and BDF too: their error control will not
step over an accurately resolved undamped oscillation), which limits the full
model to a few times real time.  ``max_frequency`` (e.g. 10 rad/s) truncates the
elastic subspace to its fixed-interface modes below that frequency
(:class:`srms_core.reduced.ElasticTruncation`, exact restriction of the
Lagrangian: conservation laws still hold); with ``method='LSODA'`` (a stiff
servo becomes a fast real pole it handles implicitly) and rtol 1e-6 a 600 s
loaded slew runs at about 1200x real time (``bench/bench_simulate.py``).

Integration coordinates: deviations from the configuration at the last model
change, in the M-orthonormal modes of the linearisation there (every mode its
own component, so each is held to its own amplitude by the error control).

Mode sets: one per brake configuration, computed at ``modes_at_deg`` (cached);
with ``mode_set='held'`` (default) a joint under a rate/position servo takes the
locked configuration's modes (a stiff servo holds the joint for vibration).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.linalg.lapack

from .joints import (DriveParams, Drives, carry_over, check_damping_ratio, check_joint,
                     modal_damping_matrix)
from .params import ArmModel
from .reduced import ElasticTruncation, ReducedModel, mode_basis, SHAPE_SOURCES, _theta3

__all__ = ["SimState", "Simulator", "METHODS", "MODE_SETS", "bang_bang_slew", "rate_slew", "residual_vibration",
           "parse_bang_bang", "parse_rate", "simulate_report", "series_to_csv", "Series"]

#: Which configuration's exact modes a joint's state selects (see :class:`Simulator`).
MODE_SETS = ("held", "brakes")
#: Integration methods (scipy.integrate OdeSolver classes) accepted by :class:`Simulator`.
METHODS = ("DOP853", "RK45", "Radau", "BDF", "LSODA")
_IMPLICIT = ("Radau", "BDF", "LSODA")


@dataclass
class SimState:
    """A snapshot of the simulation (SI units, radians).

    Attributes
    ----------
    t : float [s]
    theta, theta_dot : ndarray (3,) [rad], [rad/s]
        Joint angles (relative rotations across the joints, incl. spring deflection).
    effort : ndarray (3,) [N m]
        Torque transmitted by each joint: drive torque (unlocked joints; the drive of a
        locked joint is idle) plus the joint spring's torque -lambda_j (theta_j -
        theta_held_j) (the brake on a locked joint, the small residual stiffness on an
        unlocked one).
    modal, modal_dot : ndarray (k,)
        Modal coordinates and rates, link 1 first (see ``modal_labels``).
    modal_labels : list[str]
    tip_deflection : ndarray (3,) [m]
        Elastic deflection of the payload centre G relative to the rigid arm at the
        same joint angles, (x, y, 0) in the Shuttle body frame.
    ee_tip_deflection : ndarray (3,) [m]
        The same for the end-effector tip (O3 + L3 along the end effector).
    shuttle_pose : ndarray (3,) [m, m, rad]
        Position of the Shuttle centre of mass and attitude (fixed base: (dy, 0, 0)).
    shuttle_velocity : ndarray (3,) [m/s, m/s, rad/s]
    energy, kinetic_energy, potential_energy : float [J]
    linear_momentum : ndarray (2,) [kg m/s]
    angular_momentum : float [kg m^2/s]
        About the inertial origin (the reference position of O1).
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
    linear_momentum: np.ndarray
    angular_momentum: float
    locked: tuple


def _check_pos(name, value, low, high, unit):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or not low < value <= high:
        raise ValueError(f"{name} must be a number in ({low:g}, {high:g}] [{unit}], got {value!r}")
    return float(value)


class Simulator:
    """Stepping engine for the reduced model with brakes, drives and optional damping.

    Parameters
    ----------
    arm : ArmModel
        Parameters, initial brakes, base and initial joint angles.
    modes_per_link : int, 1..40
        Exact modes per link (polynomial shapes, Section 6.2).
    damping_ratio : float in [0, 1)
        Modal damping ratio of every flexible mode (default 0: conservative).
    rtol, atol : float
        Integration tolerances (relative in (0, 0.1], absolute in (0, 1]; the state
        is in SI units: m, rad, modal coordinates [kg^0.5 m], and their rates).
    method : str, one of METHODS
    drive_params : DriveParams, optional
        Torque and rate limits, servo gains.
    modes_at_deg : 3 floats [deg], optional
        Joint angles at which every mode set is computed (default: the arm's
        initial angles). One mode set serves all joint angles (Section 6.3,
        Tables 2-3); a new one is computed (and cached) per brake configuration.
    mode_set : {'held', 'brakes'}
        Which exact modes supply the shapes. 'brakes': those of the brake
        configuration. 'held' (default): a joint whose rate or position servo is
        active counts as held, as for vibration a stiff servo holds the joint (the
        default rate servo's damping, 5e6 N m s/rad at the shoulder, is several
        times the arm's modal impedance): for a servo slew of the loaded arm this
        cuts the error of the payload deflection with one mode per link from ~30 %
        to ~7 % (bench/bench_simulate.py). Springs and gear inertias always follow
        the brakes.
    max_frequency : float [rad/s], optional
        If given, truncate the elastic coordinates to the fixed-interface modes
        below this frequency (:class:`srms_core.reduced.ElasticTruncation`): much
        larger time steps, at the price of the truncated stiff modes. Default None:
        the full tangent-frame model.
    source : {'poly', 'exact', 'clamped-free'}
    tol : float
        Polynomial tolerance.
    """

    def __init__(self, arm: ArmModel, modes_per_link: int = 1, damping_ratio: float = 0.0,
                 rtol: float = 1e-9, atol: float = 1e-12, *, method: str = "DOP853",
                 drive_params: DriveParams | None = None, modes_at_deg=None, max_frequency=None,
                 mode_set: str = "held", source: str = "poly", tol: float = 1e-3):
        if not isinstance(arm, ArmModel):
            raise ValueError(f"arm must be an srms_core.ArmModel, got {type(arm).__name__}")
        if isinstance(modes_per_link, bool) or not isinstance(modes_per_link, (int, np.integer)) \
                or not 1 <= modes_per_link <= 40:
            raise ValueError(f"modes_per_link must be an integer in [1, 40], got {modes_per_link!r}")
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if source not in SHAPE_SOURCES:
            raise ValueError(f"source must be one of {SHAPE_SOURCES}, got {source!r}")
        if max_frequency is not None:
            _check_pos("max_frequency", max_frequency, 0.0, math.inf, "rad/s")
        if mode_set not in MODE_SETS:
            raise ValueError(f"mode_set must be one of {MODE_SETS}, got {mode_set!r}")
        self.mode_set = mode_set
        self.arm = arm
        self.modes_per_link = int(modes_per_link)
        self.damping_ratio = check_damping_ratio(damping_ratio)
        self.rtol = _check_pos("rtol", rtol, 0.0, 0.1, "1")
        self.atol = _check_pos("atol", atol, 0.0, 1.0, "state units")
        self.method = method
        self.source = source
        self.tol = tol
        self.max_frequency = None if max_frequency is None else float(max_frequency)
        self.modes_at_deg = _theta3(arm.theta_deg if modes_at_deg is None else modes_at_deg, "modes_at_deg")
        self.drives = Drives(drive_params)
        self._cache: dict = {}
        self._bases: dict = {}
        self._key = None
        self._solver = None
        self.n_rhs = 0
        self.reset()

    # -- configuration ------------------------------------------------------------
    def _mode_set_locked(self, locked) -> tuple:
        """Brake states of the configuration whose exact modes serve as shapes: with
        ``mode_set='held'`` a joint under a rate or position servo counts as held."""
        if self.mode_set == "brakes":
            return tuple(locked)
        return tuple(bool(b) or self.drives.mode[j] in ("velocity", "position") for j, b in enumerate(locked))

    def _config(self, key: tuple):
        """(ReducedModel, ElasticTruncation or None, damping matrix or None) of a key
        (brake states, mode-set brake states), cached; mode sets cached apart."""
        if key not in self._cache:
            locked, ms_locked = key
            if ms_locked not in self._bases:
                ms_arm = self.arm.with_configuration(locked=ms_locked, theta_deg=self.modes_at_deg)
                self._bases[ms_locked] = mode_basis(ms_arm, self.modes_per_link, self.source, self.tol)
            model = ReducedModel(self.arm.with_configuration(locked=locked), self._bases[ms_locked])
            tr = None if self.max_frequency is None else ElasticTruncation(model, self.max_frequency)
            C = modal_damping_matrix(model, self.damping_ratio, np.radians(self.modes_at_deg), tr)
            self._cache[key] = (model, tr, C)
        return self._cache[key]

    def _switch(self, locked: tuple) -> None:
        """Go to brake states ``locked`` (and the mode set the drives imply), carrying
        the state over when the model changes."""
        key = (tuple(locked), self._mode_set_locked(locked))
        if key == self._key:
            return
        old_model = self._model
        q, qd = self._full(self._y)
        model = self._config(key)[0]
        qn, qdn = carry_over(old_model, model, q, qd)
        self._install(key, qn, qdn)

    def _install(self, key, q, qd):
        """Make configuration ``key`` current with the full state (q, q').

        Integration coordinates x: q = q0 + T x with q0 the configuration at this
        moment (the error control is relative to |x|, which must not be dominated by
        constant offsets such as theta1 = pi/2) and T = T0 Phi, T0 the identity or the
        truncation's basis and Phi the M-orthonormal modes of the linearisation here:
        every mode is its own component of x, so the error control holds each mode
        to its own amplitude (in SI coordinates M(q) spans ~14 decades, the payload
        against the light links, and a stiff mode's error would hide under a slow
        coordinate's magnitude)."""
        self._key = key
        self._locked = key[0]
        self._model, self._tr, C = self._config(key)
        m, tr = self._model, self._tr
        T0 = np.eye(m.nq) if tr is None else tr.T
        self._q0 = np.zeros(m.nq) if tr is None else tr.q0(self._held)
        M0 = T0.T @ m.mass_matrix(q) @ T0
        _, Phi = scipy.linalg.eigh(T0.T @ m.K @ T0, M0)
        self._T = T0 @ Phi
        self._C = None if C is None else Phi.T @ C @ Phi
        x, xd = self._project(q, qd)
        self._q0 = np.array(q, dtype=float) if tr is None else self._q0 + self._T @ x
        self._view = m.expansion.restrict(self._T, self._q0)
        self._nx = len(x)
        if m.free and tr is not None:
            # the projection onto the truncated subspace changes the momentum slightly:
            # restore it with the Shuttle's velocity (in span(T): the pose is kept in x)
            Cn = m.charge_matrix(self._q0)
            dv = np.linalg.solve(Cn[:, :3], m.charge_matrix(q) @ qd - Cn @ (self._T @ xd))
            E = np.zeros((m.nq, 3))
            E[:3, :3] = np.eye(3)
            xd = xd + np.linalg.lstsq(self._T, E @ dv, rcond=None)[0]
        self._y = np.concatenate([np.zeros_like(x), xd])
        self._h = None
        self._solver = None

    def _project(self, q, qd):
        """(x, x') closest to (q, q') in the kinetic-energy metric (exact without truncation)."""
        A = self._T.T @ self._model.mass_matrix(q)
        G = A @ self._T
        return np.linalg.solve(G, A @ (q - self._q0)), np.linalg.solve(G, A @ qd)

    def _full(self, y):
        """(q, q') of a state vector y = [x, x']."""
        nx = self._nx
        return self._q0 + self._T @ y[:nx], self._T @ y[nx:]

    @property
    def model(self) -> ReducedModel:
        """The reduced model of the current brake configuration."""
        return self._model

    @property
    def truncation(self):
        """The :class:`srms_core.reduced.ElasticTruncation` in use, or None."""
        return self._tr

    @property
    def locked(self) -> tuple:
        """Current brake states (3 bool, True = locked)."""
        return self._locked

    @property
    def mode_set_locked(self) -> tuple:
        """Brake states of the configuration whose exact modes are in use."""
        return self._key[1]

    def reset(self) -> None:
        """Back to t = 0: the arm's brakes and joint angles, at rest, undeformed,
        drives off ('none')."""
        for j in range(3):
            self.drives.set_command(j, "none")
        locked = tuple(bool(b) for b in self.arm.locked)
        key = (locked, self._mode_set_locked(locked))
        model = self._config(key)[0]
        self._held = np.array(self.arm.theta, dtype=float)
        self._install(key, model.q_reference(self.arm.theta), np.zeros(model.nq))
        self.time = 0.0

    def set_locked(self, j, locked) -> None:
        """Apply (``locked=True``) or release joint ``j``'s brake (j in 0..2).

        Applying holds the current joint angle; the state stays continuous and the
        modal state is carried onto the new configuration's mode set
        (:func:`srms_core.joints.carry_over`).
        """
        j = check_joint(j)
        if not isinstance(locked, (bool, np.bool_)):
            raise ValueError(f"locked must be a boolean (True = brake on), got {locked!r}")
        new = list(self._locked)
        new[j] = bool(locked)
        if tuple(new) == self._locked:
            return
        if locked:
            q, _ = self._full(self._y)
            self._held[j] = q[self._model.layout.theta[j]]
        self._switch(tuple(new))

    def set_command(self, j, mode: str, value: float = 0.0) -> None:
        """Drive command of joint ``j`` (0..2): ``mode`` 'effort' [N m], 'velocity'
        [rad/s], 'position' [rad] or 'none'. Raises ValueError beyond the limits of
        :class:`srms_core.joints.DriveParams`. A locked joint's drive is idle until
        its brake is released. With ``mode_set='held'``, switching an unlocked joint
        between a servo mode and a torque mode changes the mode set (state carried
        over as for a brake)."""
        self.drives.set_command(j, mode, value)
        self._solver = None
        self._switch(self._locked)

    def set_modal(self, values, rates=None) -> None:
        """Set the modal coordinates (k,) (and rates (k,), default unchanged), link 1
        first. With a truncation the nearest representable state is taken."""
        m = self._model
        k = m.n_modal
        lay = m.layout
        idx = np.concatenate([lay.eta1, lay.eta2])
        for name, v in (("modal values", values), ("modal rates", rates)):
            if v is None:
                continue
            a = np.asarray(v, dtype=float) if not isinstance(v, (str, bytes)) else None
            if a is None or a.shape != (k,) or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be {k} finite numbers ({', '.join(m.basis.labels)}), got {v!r}")
        q, qd = (np.array(v) for v in self._full(self._y))
        q[idx] = np.asarray(values, dtype=float)
        if rates is not None:
            qd[idx] = np.asarray(rates, dtype=float)
        self._install(self._key, q, qd)

    def excite_mode(self, amplitude: float, mode: int = 0) -> None:
        """Displace the arm (at rest) along flexible mode ``mode`` (0-based) of the
        linearised model (Eq. 28) at the current joint angles; ``amplitude`` is the
        coordinate of the mass-normalised eigenvector [kg^0.5 m]."""
        if isinstance(amplitude, bool) or not isinstance(amplitude, (int, float)) or not math.isfinite(amplitude):
            raise ValueError(f"amplitude must be a finite number, got {amplitude!r}")
        m = self._model
        q, _ = self._full(self._y)
        K, M = m.linearise(q[m.layout.theta])
        T = self._T
        lam, V = scipy.linalg.eigh(T.T @ K @ T, T.T @ M @ T)
        k = m.n_near_zero()
        if isinstance(mode, bool) or not isinstance(mode, (int, np.integer)) or not 0 <= mode < len(lam) - k:
            raise ValueError(f"mode must be an integer in [0, {len(lam) - k - 1}], got {mode!r}")
        nx = self._nx
        self._y[:nx] += amplitude * V[:, k + mode]
        self._y[nx:] = 0.0
        self._h = None
        self._solver = None

    # -- integration ----------------------------------------------------------------
    def _functions(self):
        """(fun, jac) of the first-order system y = [x, x'] for the current inputs."""
        m, C, view = self._model, self._C, self._view
        nq, nb, nx = m.nq, m.layout.nb, self._nx
        sl = slice(nb, nb + 3)
        lamheld = np.zeros(nq)
        lamheld[sl] = m.lam * self._held
        T, q0 = self._T, self._q0
        Kx = T.T @ m.K @ T                        # stiffness in x
        cx = T.T @ (lamheld - m.K @ q0)           # spring preload about the held angles
        Tth = np.ascontiguousarray(T[sl])         # joint angles: theta = th0 + Tth x
        th0 = q0[sl]
        TthT = np.ascontiguousarray(Tth.T)
        unlocked = ~np.asarray(self._locked)
        drives = self.drives
        feedback = drives.is_feedback()
        fconst = cx + TthT @ drives.torque(np.zeros(3), np.zeros(3), unlocked)
        solve = np.linalg.solve
        dposv = scipy.linalg.lapack.dposv
        mab = view.mass_and_bias
        sim = self

        def fun(t, y):
            sim.n_rhs += 1
            x, xd = y[:nx], y[nx:]
            M, h, _, _ = mab(x, xd)
            if feedback:
                f = cx + TthT @ drives.torque(th0 + Tth @ x, Tth @ xd, unlocked) - h - Kx @ x
            else:
                f = fconst - h - Kx @ x
            if C is not None:
                f -= C @ xd
            _, a, info = dposv(M, f)            # M is symmetric positive definite
            return np.concatenate((xd, a if info == 0 else solve(M, f)))

        p = drives.params
        eye = np.eye(nx)

        def jac(t, y):
            x, xd = y[:nx], y[nx:]
            M, h, Mq, F = mab(x, xd)
            tau = drives.torque(th0 + Tth @ x, Tth @ xd, unlocked)
            f = cx + TthT @ tau - h - Kx @ x
            Cq = Mq.T @ F - F.T @ Mq + ((F @ xd) @ view.Mflat).reshape(nx, nx)   # d h / d x'
            kj, cj = np.zeros(3), np.zeros(3)
            for j in range(3):
                if unlocked[j] and abs(tau[j]) < p.torque_limit[j]:
                    if drives.mode[j] == "velocity":
                        cj[j] = p.rate_gain[j]
                    elif drives.mode[j] == "position":
                        kj[j], cj[j] = p.position_kp[j], p.position_kd[j]
            Cq += TthT @ (cj[:, None] * Tth)
            if C is not None:
                f = f - C @ xd
                Cq += C
            Minv = np.linalg.inv(M)
            xdd = Minv @ f
            Kq = Kx + TthT @ (kj[:, None] * Tth) + (view._Mt2 @ xdd).reshape(-1, nx).T @ F  # + dM/dx x''
            J = np.zeros((2 * nx, 2 * nx))
            J[:nx, nx:] = eye
            J[nx:, :nx] = -Minv @ Kq
            J[nx:, nx:] = -Minv @ Cq
            return J

        return fun, jac

    def advance(self, dt: float, sample_times=None) -> list | None:
        """Integrate ``dt`` seconds with the current inputs held.

        Parameters
        ----------
        dt : float >= 0 [s]
        sample_times : array_like, optional
            Increasing times in (t, t + dt] [s] at which to return states (from the
            integrator's dense output).

        Returns
        -------
        list[SimState] at ``sample_times``, or None.
        """
        if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)) \
                or not math.isfinite(dt) or dt < 0:
            raise ValueError(f"dt must be a finite number >= 0 [s], got {dt!r}")
        t0, t1 = self.time, self.time + float(dt)
        te = None
        if sample_times is not None:
            te = np.atleast_1d(np.asarray(sample_times, dtype=float))
            tol_t = 1e-9 * max(1.0, abs(t1))
            if te.ndim != 1 or np.any(~np.isfinite(te)) or np.any(te <= t0 - tol_t) \
                    or np.any(te > t1 + tol_t) or np.any(np.diff(te) < 0):
                raise ValueError(f"sample_times must be increasing times in ({t0:g}, {t1:g}] s, "
                                 f"got {sample_times!r}")
            te = np.clip(te, t0, t1)
        if dt == 0:
            return None if te is None else [self.state() for _ in te]
        solver = self._solver
        if solver is None:
            fun, jac = self._functions()
            kw = {"jac": jac} if self.method in _IMPLICIT else {}
            if self._h is not None:
                kw["first_step"] = min(self._h, float(dt))
            # a far bound: the solver lives on across advance() calls while the inputs
            # stay the same (no restart, no order/step-size ramp-up every call)
            horizon = t0 + max(1e6, 1e3 * float(dt))
            solver = getattr(scipy.integrate, self.method)(fun, t0, self._y, horizon, rtol=self.rtol,
                                                           atol=self.atol, **kw)
            self._solver = solver
        out, k = [], 0
        if te is not None:                      # samples inside the step already taken
            k = self._emit(solver, te, 0, out)
        while solver.t < t1:
            t_prev = solver.t
            message = solver.step()  # an OdeSolver has no .message: step() returns it
            if solver.status == "failed":
                self._solver = None
                raise RuntimeError(f"integration failed at t = {solver.t:.6g} s: {message}")
            if solver.t == t_prev:
                self._solver = None
                raise RuntimeError(f"integration stalled at t = {solver.t:.6g} s")
            self._h = solver.step_size
            if te is not None:
                k = self._emit(solver, te, k, out)
        self._y = np.array(solver.y if solver.t == t1 else solver.dense_output()(t1), dtype=float)
        self.time = t1
        return out if te is not None else None

    def _emit(self, solver, te, k, out) -> int:
        """Append the states at the sample times te[k:] covered by the solver's last step."""
        if k < len(te) and te[k] <= solver.t and solver.t_old is not None:
            sol = solver.dense_output()
            while k < len(te) and te[k] <= solver.t:
                out.append(self._state_of(te[k], solver.y if te[k] == solver.t else sol(te[k])))
                k += 1
        return k

    # -- readout ----------------------------------------------------------------------
    def state(self) -> SimState:
        """The current :class:`SimState`."""
        return self._state_of(self.time, self._y)

    def _state_of(self, t, y) -> SimState:
        m = self._model
        lay = m.layout
        q, qd = self._full(np.asarray(y, dtype=float))
        th, thd = q[lay.theta], qd[lay.theta]
        unlocked = ~np.asarray(self._locked)
        tau = self.drives.torque(th, thd, unlocked) - m.lam * (th - self._held)
        T, V = m.energy(q, qd, self._held)
        P, H = m.momentum(q, qd)
        pts = m.points(q)
        q0 = q.copy()
        q0[lay.eta1] = 0.0
        q0[lay.eta2] = 0.0
        pr = m.points(q0)
        phi = q[2] if m.free else 0.0
        c, s = math.cos(phi), math.sin(phi)
        R = np.array([[c, s], [-s, c]])          # inertial -> Shuttle body frame

        def body(v):
            return np.concatenate([R @ v, [0.0]])

        idx = np.concatenate([lay.eta1, lay.eta2])
        if m.free:
            pose, vel = q[:3].copy(), qd[:3].copy()
        else:
            pose, vel = np.array([self.arm.dy, 0.0, 0.0]), np.zeros(3)
        return SimState(
            t=float(t), theta=th.copy(), theta_dot=thd.copy(), effort=tau,
            modal=q[idx].copy(), modal_dot=qd[idx].copy(), modal_labels=list(m.basis.labels),
            tip_deflection=body(pts["G"] - pr["G"]), ee_tip_deflection=body(pts["ee"] - pr["ee"]),
            shuttle_pose=pose, shuttle_velocity=vel, energy=T + V, kinetic_energy=T, potential_energy=V,
            linear_momentum=P, angular_momentum=H, locked=self._locked)


# ---------------------------------------------------------------------------
# Time series and scenarios
# ---------------------------------------------------------------------------
_FIELDS = ("theta", "theta_dot", "effort", "modal", "modal_dot", "tip_deflection", "ee_tip_deflection",
           "shuttle_pose", "energy", "linear_momentum", "angular_momentum")


@dataclass
class Series:
    """Sampled states: ``t`` (n,) and one array per :class:`SimState` field (n, ...)."""

    t: np.ndarray
    data: dict
    modal_labels: list = field(default_factory=list)

    @classmethod
    def of(cls, states: list) -> "Series":
        data = {k: np.array([getattr(s, k) for s in states]) for k in _FIELDS}
        return cls(np.array([s.t for s in states]), data, states[0].modal_labels if states else [])

    def __getitem__(self, key):
        return self.t if key == "t" else self.data[key]


def _events_run(sim: Simulator, duration: float, events: list, sample_dt: float, progress=None) -> Series:
    """Run ``duration`` s, applying ``events`` [(time, callable(sim))] in time order,
    sampling every ``sample_dt`` s (and at t = 0)."""
    duration = _check_duration(duration)
    sample_dt = _check_pos("sample_dt", sample_dt, 0.0, max(duration, 1e-9), "s")
    n = int(math.floor(duration / sample_dt + 1e-9))
    samples = list(np.arange(1, n + 1) * sample_dt)
    if not samples or samples[-1] < duration - 1e-9:
        samples.append(duration)
    samples = np.array(samples)
    evs = sorted([e for e in events if e[0] <= duration], key=lambda e: e[0])
    states = [sim.state()]
    t_stop = sorted({float(e[0]) for e in evs if e[0] > 0} | {duration})
    for t, act in evs:
        if t <= 0:
            act(sim)
    states = [sim.state()]
    chunk = max(duration / 50.0, sample_dt)
    for ts in t_stop:
        while sim.time < ts - 1e-12:
            t_end = min(ts, sim.time + chunk)
            mask = (samples > sim.time + 1e-12) & (samples <= t_end + 1e-12)
            out = sim.advance(t_end - sim.time, samples[mask] if mask.any() else None)
            if out:
                states.extend(out)
            if progress is not None:
                progress(min(1.0, sim.time / duration))
        for t, act in evs:
            if abs(t - ts) <= 1e-12 and t > 0:
                act(sim)
    return Series.of(states)


def _check_duration(duration):
    if isinstance(duration, bool) or not isinstance(duration, (int, float, np.integer, np.floating)) \
            or not math.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a finite number > 0 [s], got {duration!r}")
    return float(duration)


def _released(arm: ArmModel, joints) -> ArmModel:
    locked = list(arm.locked)
    for j in joints:
        locked[j] = False
    return arm.with_configuration(locked=locked)


def bang_bang_slew(arm: ArmModel, joint: int, torque: float, t_half: float, duration: float, *,
                   sample_dt: float = 0.5, progress=None, **sim_kw) -> Series:
    """Bang-bang torque slew: +torque for ``t_half`` s, -torque for ``t_half`` s on
    joint ``joint`` (0..2, brake released at t = 0), then no torque.

    Parameters
    ----------
    arm : ArmModel
    joint : int, 0..2
    torque : float [N m], within the torque limit
    t_half : float > 0 [s]
    duration : float > 0 [s]
    sample_dt : float > 0 [s]
    **sim_kw : passed to :class:`Simulator`

    Returns
    -------
    Series
    """
    j = check_joint(joint)
    t_half = _check_pos("t_half", t_half, 0.0, 1e7, "s")
    sim = Simulator(_released(arm, [j]), **sim_kw)
    sim.drives.set_command(j, "effort", torque)  # validates before running
    sim.drives.set_command(j, "none")
    events = [(0.0, lambda s: s.set_command(j, "effort", torque)),
              (t_half, lambda s: s.set_command(j, "effort", -torque)),
              (2 * t_half, lambda s: s.set_command(j, "none"))]
    return _events_run(sim, duration, events, sample_dt, progress)


def rate_slew(arm: ArmModel, joint: int, rate: float, t_slew: float, duration: float, *,
              t_brake: float | None = None, sample_dt: float = 0.5, progress=None, **sim_kw) -> Series:
    """Rate-command slew: the rate servo of joint ``joint`` (0..2, brake released at
    t = 0) is commanded ``rate`` [rad/s] for ``t_slew`` s, then 0; optionally the
    brake is applied at ``t_brake`` s (>= t_slew). The joint ends near its initial
    angle + rate * t_slew (the servo's lag during acceleration is recovered while
    it decelerates).

    Returns
    -------
    Series
    """
    j = check_joint(joint)
    t_slew = _check_pos("t_slew", t_slew, 0.0, 1e7, "s")
    if t_brake is not None:
        t_brake = _check_pos("t_brake", t_brake, 0.0, 1e7, "s")
        if t_brake < t_slew:
            raise ValueError(f"t_brake must be >= t_slew = {t_slew:g} s, got {t_brake!r}")
    sim = Simulator(_released(arm, [j]), **sim_kw)
    sim.drives.set_command(j, "velocity", rate)  # validates
    sim.drives.set_command(j, "none")
    events = [(0.0, lambda s: s.set_command(j, "velocity", rate)),
              (t_slew, lambda s: s.set_command(j, "velocity", 0.0))]
    if t_brake is not None:
        events.append((t_brake, lambda s: (s.set_command(j, "none"), s.set_locked(j, True))))
    return _events_run(sim, duration, events, sample_dt, progress)


def residual_vibration(series: Series, t_from: float) -> dict:
    """Residual vibration of the payload centre after ``t_from`` [s]: peak and RMS
    magnitude of the elastic deflection [m] in the first and the last third of the
    interval, and their ratio (1 = persists, < 1 = decays)."""
    t = series.t
    d = np.linalg.norm(series["tip_deflection"], axis=1)
    sel = t >= t_from
    if np.count_nonzero(sel) < 6:
        raise ValueError(f"residual_vibration needs >= 6 samples after t_from = {t_from!r} s")
    ts, ds = t[sel], d[sel]
    n3 = len(ts) // 3
    first, last = ds[:n3], ds[-n3:]
    return {"t_from_s": float(t_from), "peak_m": float(ds.max()), "rms_m": float(np.sqrt(np.mean(ds**2))),
            "peak_first_third_m": float(first.max()), "peak_last_third_m": float(last.max()),
            "decay_ratio": float(last.max() / first.max()) if first.max() > 0 else 1.0}


# ---------------------------------------------------------------------------
# CLI support
# ---------------------------------------------------------------------------
def _fields(text, name, n_min, n_max, fmt):
    if isinstance(text, str):
        parts = text.split(":")
    else:
        parts = list(text)
    if not n_min <= len(parts) <= n_max:
        raise ValueError(f"{name} must be {fmt}, got {text!r}")
    try:
        joint = int(parts[0])
        vals = [float(p) for p in parts[1:]]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {fmt}, got {text!r}") from None
    if str(parts[0]).strip() not in ("1", "2", "3") and joint not in (1, 2, 3):
        raise ValueError(f"{name}: JOINT must be 1, 2 or 3, got {parts[0]!r}")
    if joint not in (1, 2, 3):
        raise ValueError(f"{name}: JOINT must be 1, 2 or 3, got {parts[0]!r}")
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{name} must be {fmt} with finite numbers, got {text!r}")
    return joint, vals


def parse_bang_bang(text) -> tuple[int, float, float]:
    """``'JOINT:TORQUE_NM:T_HALF_S'`` (or a 3-sequence) -> (joint 1..3, torque [N m], t_half [s])."""
    fmt = "JOINT:TORQUE_NM:T_HALF_S (JOINT 1, 2 or 3; T_HALF_S > 0)"
    joint, (tq, th) = _fields(text, "bang_bang", 3, 3, fmt)
    if th <= 0:
        raise ValueError(f"bang_bang: T_HALF_S must be > 0, got {th!r}")
    return joint, tq, th


def parse_rate(text) -> tuple[int, float, float, float | None]:
    """``'JOINT:RAD_S:T_S[:T_BRAKE_S]'`` (or a 3/4-sequence) -> (joint 1..3, rate
    [rad/s], slew time [s], brake time [s] or None)."""
    fmt = "JOINT:RAD_S:T_S[:T_BRAKE_S] (JOINT 1, 2 or 3; T_S > 0; T_BRAKE_S >= T_S)"
    joint, vals = _fields(text, "rate", 3, 4, fmt)
    rate, ts = vals[0], vals[1]
    tb = vals[2] if len(vals) > 2 else None
    if ts <= 0:
        raise ValueError(f"rate: T_S must be > 0, got {ts!r}")
    if tb is not None and tb < ts:
        raise ValueError(f"rate: T_BRAKE_S must be >= T_S = {ts:g}, got {tb!r}")
    return joint, rate, ts, tb


def simulate_report(arm: ArmModel, duration: float, bang_bang=None, rate=None, initial_modal=None,
                    progress=None, *, sample_dt: float | None = None, modes_per_link: int = 1,
                    damping_ratio: float = 0.0, rtol: float = 1e-9, atol: float = 1e-12,
                    method: str = "DOP853", max_frequency: float | None = None) -> dict:
    """JSON-ready time series of a simulation (schema ``srms.simulate/1``).

    Parameters
    ----------
    arm : ArmModel
        Parameters, brakes, base and initial joint angles (also where the mode set
        is computed).
    duration : float > 0 [s]
    bang_bang : str 'JOINT:TORQUE_NM:T_HALF_S' or (joint 1..3, torque, t_half), optional
    rate : str 'JOINT:RAD_S:T_S[:T_BRAKE_S]' or (joint 1..3, rate, t_slew[, t_brake]), optional
        The slewed joints' brakes are released at t = 0.
    initial_modal : sequence of k floats, optional
        Initial modal coordinates (k = 2 * modes_per_link, link 1 first).
    progress : callable(fraction in [0, 1]), optional
    sample_dt : float [s], optional
        Output interval (default duration / 1000, at most 0.5 s).
    modes_per_link, damping_ratio, rtol, atol, method, max_frequency : see :class:`Simulator`
        (``max_frequency`` [rad/s]: truncate the elastic subspace, much faster).

    Returns
    -------
    dict: ``t`` (n,), ``theta``/``theta_dot``/``effort`` (n, 3), ``modal``/``modal_dot``
    (n, k), ``tip_deflection``/``ee_tip_deflection`` (n, 3) [m, Shuttle frame],
    ``shuttle_pose`` (n, 3), ``energy`` (n,), for the free base ``linear_momentum``
    (n, 2) and ``angular_momentum`` (n,); ``modal_labels``, ``summary``, ``inputs``.
    """
    duration = _check_duration(duration)
    if sample_dt is None:
        sample_dt = min(0.5, duration / 1000.0)
    bb = parse_bang_bang(bang_bang) if bang_bang is not None else None
    rt = parse_rate(rate) if rate is not None else None
    if bb and rt and bb[0] == rt[0]:
        raise ValueError(f"bang_bang and rate act on the same joint {bb[0]}; use one scenario per joint")
    released = [x[0] - 1 for x in (bb, rt) if x]
    sim = Simulator(_released(arm, released), modes_per_link, damping_ratio, rtol, atol, method=method,
                    max_frequency=max_frequency)
    events = []
    if bb:
        j, tq, th = bb[0] - 1, bb[1], bb[2]
        sim.drives.set_command(j, "effort", tq)
        sim.drives.set_command(j, "none")
        events += [(0.0, lambda s: s.set_command(j, "effort", tq)),
                   (th, lambda s: s.set_command(j, "effort", -tq)),
                   (2 * th, lambda s: s.set_command(j, "none"))]
    if rt:
        jr, w, ts, tb = rt[0] - 1, rt[1], rt[2], rt[3]
        sim.drives.set_command(jr, "velocity", w)
        sim.drives.set_command(jr, "none")
        events += [(0.0, lambda s: s.set_command(jr, "velocity", w)),
                   (ts, lambda s: s.set_command(jr, "velocity", 0.0))]
        if tb is not None:
            events.append((tb, lambda s: (s.set_command(jr, "none"), s.set_locked(jr, True))))
    if initial_modal is not None:
        sim.set_modal(initial_modal)
    locked0 = sim.locked
    ser = _events_run(sim, duration, events, sample_dt, progress)
    free = arm.base == "free"
    E = ser["energy"]
    out = {
        "schema": "srms.simulate/1",
        "inputs": {"joints": arm.joints_label, "base": arm.base, "theta_deg": list(arm.theta_deg),
                   "duration_s": duration, "sample_dt_s": float(sample_dt),
                   "bang_bang": list(bb) if bb else None, "rate": list(rt) if rt else None,
                   "initial_modal": None if initial_modal is None else [float(v) for v in initial_modal],
                   "modes_per_link": int(modes_per_link), "damping_ratio": float(damping_ratio),
                   "rtol": rtol, "atol": atol, "method": method, "max_frequency_rad_s": max_frequency,
                   "joints_during_run": "-".join("1" if b else "0" for b in locked0),
                   "modes_at_deg": list(sim.modes_at_deg), "params": arm.to_nested()},
        "frames": {"tip_deflection": "Shuttle body frame (x along the Shuttle axis, y in the arm plane), m",
                   "angular_momentum": "about the inertial origin (reference position of O1), kg m^2/s"},
        "modal_labels": list(ser.modal_labels),
        "t": ser.t.tolist(),
    }
    for k in ("theta", "theta_dot", "effort", "modal", "modal_dot", "tip_deflection", "ee_tip_deflection",
              "shuttle_pose", "energy"):
        out[k] = ser[k].tolist()
    if free:
        out["linear_momentum"] = ser["linear_momentum"].tolist()
        out["angular_momentum"] = ser["angular_momentum"].tolist()
    summary = {"final_theta_deg": np.degrees(ser["theta"][-1]).tolist(),
               "max_tip_deflection_m": float(np.max(np.linalg.norm(ser["tip_deflection"], axis=1))),
               "energy_initial_J": float(E[0]), "energy_final_J": float(E[-1]),
               "rhs_evaluations": int(sim.n_rhs)}
    t_quiet = max([0.0] + [e[0] for e in events])
    if t_quiet < duration and np.count_nonzero(ser.t >= t_quiet) >= 6:
        summary["residual_vibration"] = residual_vibration(ser, t_quiet)
    out["summary"] = summary
    return out


def series_to_csv(report: dict) -> str:
    """CSV text of a :func:`simulate_report` result: one row per sample, vector
    fields expanded into columns (``theta_1``, ..., ``modal_link1.mode1``...)."""
    cols = ["t"]
    data = [np.asarray(report["t"])[:, None]]
    labels = {"modal": report["modal_labels"], "modal_dot": report["modal_labels"]}
    for k in ("theta", "theta_dot", "effort", "modal", "modal_dot", "tip_deflection", "ee_tip_deflection",
              "shuttle_pose", "energy", "linear_momentum", "angular_momentum"):
        if k not in report:
            continue
        a = np.asarray(report[k], dtype=float)
        a = a[:, None] if a.ndim == 1 else a
        names = labels.get(k) or (["x", "y", "z"] if "deflection" in k else
                                  ["x", "y", "phi"] if k == "shuttle_pose" else
                                  ["x", "y"] if k == "linear_momentum" else [str(i + 1) for i in range(a.shape[1])])
        cols += [k] if a.shape[1] == 1 else [f"{k}_{n}" for n in names]
        data.append(a)
    rows = np.hstack(data)
    lines = [",".join(cols)] + [",".join(f"{v:.10g}" for v in r) for r in rows]
    return "\n".join(lines) + "\n"
