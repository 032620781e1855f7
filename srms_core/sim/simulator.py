"""The stepping simulator of the reduced tangent-frame model (Eq. 27).

:class:`Simulator` advances the reduced model of :mod:`srms_core.reduced.tangent_model` with
brakes, drives and time-varying commands::

    sim = Simulator(arm)                       # Craig-Bampton basis, generalised-alpha
    sim.set_locked(0, False)                   # release the shoulder brake (joint index 0..2)
    sim.set_profile(0, "effort", SmoothBangBang(200.0, 50.0))
    series = sim.advance(150.0, np.arange(0.5, 150.01, 0.5))

Model (defaults chosen by agreement with the independent flexible-multibody
reference, ``docs/reproduction.md``):

* basis ``'craig-bampton'``: per link the tip-displacement and tip-rotation
  constraint shapes, the link's clamped-clamped modes below ``max_frequency`` and
  the residual static correction of the others (:mod:`srms_core.modes.craig_bampton`).
  One basis serves every brake state, so a brake switch keeps the state exactly.
  ``'modes'``: the exact modes of the servo-held configuration (the paper's
  Section 6), ``modes_per_link`` per link, one mode set per brake configuration;
  ``'clamped-free'``: assumed modes;
* ``foreshortening``: the second-order axial shortening of the bent links.

Integration (``method``):

* ``'generalized-alpha'`` (default): implicit, second order, Newton on the
  complete analytic Jacobian (:mod:`srms_core.sim.integrators`), numerical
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

Modules (this one composes :class:`Simulator` and re-exports their public names):

* :mod:`srms_core.sim.state`: :class:`SimState`, :class:`IntegrationError`;
* :mod:`srms_core.sim.equations`: Lagrange's equations (Eq. 27) of one brake
  configuration, with the free base's momentum rows, residual and Jacobian;
* :mod:`srms_core.sim.error_modes`: the modes of the linearisation (Eq. 28) used by
  the step control and the high-mode damping, and the error norm in them;
* :mod:`srms_core.sim.inputs`: brakes, drive commands, set states;
  :mod:`srms_core.sim.statics`: the static deflection under a load;
* :mod:`srms_core.sim.stepping`: ``advance`` and the generalised-alpha stepping;
  :mod:`srms_core.sim.reference_method`: scipy's adaptive solvers;
* :mod:`srms_core.sim.readout`: vectorised state readout, quintic Hermite samples.
"""
from __future__ import annotations

import numpy as np

from ..model.arm import ArmModel
from ..model.validation import angles_deg, choice, integer, number
from ..modes.craig_bampton import DEFAULT_MAX_FREQUENCY, craig_bampton_basis
from ..modes.ritz_basis import SHAPE_SOURCES, mode_basis
from ..reduced.joints import DriveParams, Drives, carry_over, check_damping_ratio, modal_damping_matrix
from ..reduced.tangent_model import ReducedModel

# re-exported (noqa: F401): the names tests, the node and the docs import from srms_core.sim.simulator
from .equations import FREE_BASE_NEWTON_TOL, MOMENTUM_ROWS, AtTime, Equations  # noqa: F401
from .error_modes import (
    AMPLITUDE_FLOOR,
    ERROR_MODES_MOVE,
    HIGH_MODE_DAMPING,
    RESOLVE_FRACTION,
    RESOLVE_MAX_FACTOR,
    error_ratio,
    linearised_modes,
)
from .inputs import InputsMixin
from .integrators import GeneralizedAlpha
from .participation import SPECTRUM_GRID, basis_limit, input_forces, input_spectrum, resolver
from .readout import ReadoutMixin, hermite  # noqa: F401
from .reference_method import REFERENCE_SOLVERS, ReferenceMethodMixin
from .state import IntegrationError, SimState
from .stepping import SteppingMixin

__all__ = ["SimState", "Simulator", "METHODS", "REFERENCE_SOLVERS", "BASES", "MODE_SETS", "IntegrationError"]

#: Shape bases of the reduced model (see :class:`Simulator`).
BASES = ("craig-bampton", "modes", "clamped-free")
#: Which configuration's exact modes a joint's state selects (basis 'modes').
MODE_SETS = ("held", "brakes")
#: Integration methods.
METHODS = ("generalized-alpha", "reference")
#: Default tolerances: generalised-alpha (local error per step of each mode below the
#: cut-off, relative to that mode's amplitude in the energy norm, and absolute in
#: kg^0.5 m/s; calibrated against the flexible-multibody reference,
#: docs/reproduction.md) and scipy's (rtol, atol on the state).
DEFAULT_TOL = {"generalized-alpha": (1e-6, 1e-9), "reference": (1e-9, 1e-12)}


class Simulator(InputsMixin, SteppingMixin, ReferenceMethodMixin, ReadoutMixin):
    """Stepping engine for the reduced model with brakes, drives and time-varying commands.

    Parameters
    ----------
    arm : ArmModel
        Parameters, initial brakes, base and initial joint angles.
    basis : {'craig-bampton', 'modes', 'clamped-free'}
        Link shapes (see the module docstring).
    max_frequency : float > 0 [rad/s], optional
        Cut-off: fixed-interface link modes below it enter the Craig-Bampton basis,
        and the adaptive step resolves the modes below it (those above are quasi-static).
        None (default): the cut-off ``DEFAULT_MAX_FREQUENCY`` plus every mode above it that
        the run's inputs excite (:mod:`srms_core.sim.participation`: drives, brake
        applications, a static load; up to the basis's limit); a number is a cap: the
        excited modes above it stay unresolved and are listed in
        :attr:`unresolved_excited_modes`.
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
                 max_frequency: float | None = None, modes_per_link: int = 1,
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
        # None: the resolved modes follow the run's inputs (sim/participation.py) above the
        # default cut-off; a number: a cap (excited modes above it: unresolved_excited_modes)
        self.mode_resolution = "auto" if max_frequency is None else "cap"
        self.max_frequency = number("max_frequency", DEFAULT_MAX_FREQUENCY if max_frequency is None else max_frequency,
                                    0.0, 1e9, low_open=True, unit="rad/s")
        self._unresolved: dict = {}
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
        self.n_damped = 0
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
        """(omega (f,), B (k, nq), (nf, nr), theta, C_high, P_kept): the modes of the step
        control at the joint angles ``theta`` [rad] (default the present ones;
        :func:`srms_core.sim.error_modes.linearised_modes`), joints under a rate or
        position servo held by their brake stiffness.  Cached per configuration,
        servo state and angles rounded to ERROR_MODES_MOVE; recomputed when the
        joints have moved by ERROR_MODES_MOVE since (a mode set of other angles would
        let the modes above the cut-off leak into the error of those below)."""
        if theta is None:
            theta = self._q[self._model.layout.theta]
        theta = np.round(np.asarray(theta, dtype=float) / ERROR_MODES_MOVE) * ERROR_MODES_MOVE
        servo = tuple(not self._locked[j] and self.drives.mode[j] in ("velocity", "position") for j in range(3))
        # the drives acting (a brake application is not an input: the brake absorbs the arrested
        # rotor's energy, and the modes of the braked joint's spring above the cut-off stay
        # quasi-static and damped, high_mode_damping; resolved, their undamped vibration costs
        # 40 x the steps and integrates to a spurious energy rise, test_simulate's brake slew)
        inputs = tuple(j for j in range(3) if not self._locked[j] and self.drives.mode[j] != "none")
        key = ("error", self._key, servo, tuple(theta), inputs, self._static_load, self._spectra_version)
        if key not in self._cache:
            lk = np.asarray(self.arm.values["joints.locked_stiffness"], float)
            limit = basis_limit(self.arm) if self.mode_resolution == "auto" else self.max_frequency
            weights = [self._spectra.get(j) for j in inputs] + [None]      # None: 1 (a step; the static load)
            resolve = resolver(self._model, theta, input_forces(self._model, theta, inputs, self._static_load),
                               self.max_frequency, max(limit, self.max_frequency), self._unresolved, weights)
            w, B, counts, C_high, P_kept = linearised_modes(self._model, theta, servo, lk, self.max_frequency,
                                                            self.high_mode_damping, resolve)
            if len(self._cache) > 4096:                        # bounded: long slews revisit few angles
                self._cache = {k: v for k, v in self._cache.items() if k[0] != "error"}
            self._cache[key] = (w, B, counts, theta, C_high, P_kept)
        return self._cache[key]

    def _input_snapshot(self):
        """The drives before a change of commands (:meth:`_note_inputs`)."""
        return list(self.drives.mode), list(self.drives.profile), self.drive_torques()

    def _note_inputs(self) -> bool:
        """After new commands or profiles (their snapshot before in ``self._before``): each
        changed drive's vibration spectrum (:func:`srms_core.sim.participation.input_spectrum`,
        the profile from now on, the servo about the joint's inertia at the present state)
        raises that joint's running weight (the largest over the run: a mode a past input
        excited keeps vibrating).  True if a weight rose (the mode set is chosen anew)."""
        if self._before is None:
            return False
        modes0, profiles0, tau0 = self._before
        self._before = None
        m = self._model
        M = None
        rose = False
        for j in range(3):
            mode, prof = self.drives.mode[j], self.drives.profile[j]
            if mode == "none" or (mode == modes0[j] and prof is profiles0[j]):
                continue
            tj = m.layout.theta[j]
            if M is None:
                M = m.mass_matrix(self._q)
            rigid = list(range(m.layout.nb)) + [tj]             # the joint's inertia with the arm rigid
            J = 1.0 / np.linalg.inv(M[np.ix_(rigid, rigid)])[-1, -1]
            W = input_spectrum(prof, mode, self.time, float(tau0[j]), J, self.drives.params, j,
                               float(self._q[tj]), float(self._v[tj]))
            old = self._spectra.get(j)
            if old is None or np.any(W > old):
                self._spectra[j] = W if old is None else np.maximum(old, W)
                rose = True
        if rose:
            self._spectra_version += 1
        return rose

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
        self._eq = Equations(m, self._held, self.drives, self._C, self._locked, p0)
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
            self._eq = Equations(self._model, self._held, self.drives, self._C, self._locked, self._eq.p0)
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

    @property
    def unresolved_excited_modes(self) -> list:
        """Modes the run's inputs excited (participation above
        :data:`srms_core.sim.participation.PARTICIPATION_TOL`) that the step control left
        unresolved, above the user's ``max_frequency`` cap (or, with the automatic choice,
        above the basis's limit): [{'frequency_rad_s', 'share'}], empty if none."""
        return [{"frequency_rad_s": w, "share": s} for w, s in sorted(self._unresolved.items())]

    def settings(self) -> dict:
        """The model and integration settings (JSON-ready, for reports)."""
        return {"basis": self.basis_kind, "max_frequency_rad_s": self.max_frequency,
                "mode_resolution": self.mode_resolution,
                "modes_per_link": self.modes_per_link if self.basis_kind != "craig-bampton" else None,
                "modal_labels": self.modal_labels, "foreshortening": self.foreshortening,
                "damping_ratio": self.damping_ratio, "high_mode_damping": self.high_mode_damping,
                "method": self.method,
                "reference_solver": self.reference_solver if self.method == "reference" else None,
                "step_s": self.step, "max_step_s": self.max_step, "rho_inf": self.integrator.rho_inf,
                "rtol": self.rtol, "atol": self.atol}

    def statistics(self) -> dict:
        """Work done so far: steps, rejected steps, right-hand sides / Newton residuals,
        Jacobians, and the steps taken by the damped Newton fallback (the chord iteration
        did not converge: across a servo's saturation knee, after a torque step)."""
        return {"steps": int(self.n_steps), "rejected_steps": int(self.n_rejected),
                "rhs_evaluations": int(self.n_rhs), "jacobians": int(self.integrator.n_jacobians),
                "damped_newton_steps": int(self.n_damped),
                "unresolved_excited_modes": len(self._unresolved)}

    def reset(self) -> None:
        """Back to t = 0: the arm's brakes and joint angles, at rest, undeformed,
        drives off ('none')."""
        for j in range(3):
            self.drives.set_command(j, "none")
        self.time = 0.0
        self._static_load, self._spectra, self._before = None, {}, None
        self._spectra_version = 0
        self._unresolved.clear()                               # recorded when error modes are computed:
        self._cache = {k: v for k, v in self._cache.items() if k[0] != "error"}
        locked = tuple(bool(b) for b in self.arm.locked)
        key = (locked, self._mode_set_locked(locked))
        model = self._config(key)[0]
        self._held = np.array(self.arm.theta, dtype=float)
        self._install(key, model.q_reference(self.arm.theta), np.zeros(model.nq))
