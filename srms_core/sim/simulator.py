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

Composition: a :class:`Simulator` owns one :class:`SimulatorState` (everything that changes:
state, time, brakes, held angles, configuration, equations, step, statistics) and one frozen
:class:`SimulatorSettings`; its collaborators receive them:

* :mod:`srms_core.sim.settings`: :class:`SimulatorSettings`, validated once;
* :mod:`srms_core.sim.state`: :class:`SimulatorState`, :class:`SimState`, :class:`IntegrationError`;
* :mod:`srms_core.sim.configuration`: the basis, model and error modes of each brake
  configuration, and making one current (install, switch, reset);
* :mod:`srms_core.sim.equations`: Lagrange's equations (Eq. 27) of one brake
  configuration, with the free base's momentum rows, residual and Jacobian;
* :mod:`srms_core.sim.error_modes`: the modes of the linearisation (Eq. 28) used by
  the step control and the high-mode damping, and the error norm in them;
* :mod:`srms_core.sim.inputs`: brakes, drive commands, set states;
  :mod:`srms_core.sim.statics`: the static deflection under a load;
* :mod:`srms_core.sim.stepping`: ``advance`` and the generalised-alpha stepping;
  :mod:`srms_core.sim.reference_method`: scipy's adaptive solvers;
* :mod:`srms_core.sim.readout`: vectorised state readout, quintic Hermite samples.

Example: the first 2 s of a 200 N m smooth bang-bang shoulder slew of the default arm, in
fixed 0.05 s steps (shoulder rotation [urad] and payload-centre deflection [um] along the
Shuttle's x axis, at 1 s and 2 s)::

    >>> from srms_core import default_model
    >>> from srms_core.sim.simulator import Simulator
    >>> from srms_core.reduced.profiles import SmoothBangBang
    >>> sim = Simulator(default_model(), step=0.05)
    >>> sim.set_locked(0, False)                       # release the shoulder brake
    >>> sim.set_profile(0, "effort", SmoothBangBang(200.0, 1.0))
    >>> theta0 = sim.state().theta[0]
    >>> states = sim.advance(2.0, [1.0, 2.0])
    >>> [round(1e6 * float(s.theta[0] - theta0), 2) for s in states]
    [27.91, 80.23]
    >>> [round(1e6 * float(s.tip_deflection[0]), 1) for s in states]
    [60.6, 698.6]
    >>> sim.statistics()["steps"], sim.time
    (40, 2.0)
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..model.arm import ArmModel
from ..model.validation import angles_deg
from ..reduced.joints import Drives
from ..reduced.tangent_model import ReducedModel

# re-exported (noqa: F401): the names tests, the node and the docs import from srms_core.sim.simulator
from .configuration import Configurations
from .equations import FREE_BASE_NEWTON_TOL, AtTime, Equations  # noqa: F401
from .error_modes import (  # noqa: F401
    AMPLITUDE_FLOOR,
    ERROR_MODES_MOVE,
    HIGH_MODE_DAMPING,
    RESOLVE_FRACTION,
    RESOLVE_MAX_FACTOR,
    error_ratio,
    linearised_modes,
)
from .inputs import Inputs
from .integrators import GeneralizedAlpha
from .readout import Readout, hermite  # noqa: F401
from .reference_method import REFERENCE_SOLVERS
from .settings import BASES, DEFAULT_TOL, METHODS, MODE_SETS, SimulatorSettings  # noqa: F401
from .state import History, IntegrationError, SimState, SimulatorState
from .stepping import Stepper

__all__ = ["SimState", "History", "Simulator", "SimulatorSettings", "SimulatorState", "METHODS", "REFERENCE_SOLVERS",
           "BASES", "MODE_SETS", "IntegrationError"]

#: the read-only attributes of a Simulator that are its settings' fields (attribute: field)
SETTING_ATTRIBUTES = {"basis_kind": "basis", "max_frequency": "max_frequency", "modes_per_link": "modes_per_link",
                      "foreshortening": "foreshortening", "damping_ratio": "damping_ratio",
                      "high_mode_damping": "high_mode_damping", "method": "method",
                      "reference_solver": "reference_solver", "rtol": "rtol", "atol": "atol",
                      "mode_set": "mode_set", "source": "source", "tol": "tol"}


class Simulator:
    """Stepping engine for the reduced model with brakes, drives and time-varying commands.

    Parameters
    ----------
    arm : ArmModel
        Parameters, initial brakes, base and initial joint angles.
    settings : SimulatorSettings, optional
        Basis, mode resolution, damping and integrator (see :class:`SimulatorSettings`).
    **options : the fields of :class:`SimulatorSettings` (basis, max_frequency, modes_per_link,
        foreshortening, damping_ratio, high_mode_damping, method, step, rho_inf, rtol, atol,
        max_step, reference_solver, drive_params, modes_at_deg, mode_set, source, tol),
        which build the settings (with ``settings``: replace its fields).

    Attributes
    ----------
    arm, drives, integrator : the arm, the joint drives and the generalised-alpha integrator;
    simulator_settings : SimulatorSettings
    current : SimulatorState
        The one mutable state (its collaborators ``configs``, ``inputs``, ``stepper``,
        ``readout`` change and read it).
    basis_kind, max_frequency, ... : the settings' fields (read-only); ``step``,
        ``max_step`` (see :meth:`set_step`), ``time`` [s] and the statistics ``n_steps``,
        ``n_rejected``, ``n_rhs``, ``n_damped`` of the state.
    """

    def __init__(self, arm: ArmModel, settings: SimulatorSettings | None = None, **options):
        if not isinstance(arm, ArmModel):
            raise ValueError(f"arm must be an srms_core.ArmModel, got {type(arm).__name__}")
        unknown = sorted(set(options) - {f.name for f in dataclasses.fields(SimulatorSettings)})
        if unknown:
            raise ValueError(f"unknown Simulator option(s) {', '.join(unknown)}; the options are the fields of "
                             f"srms_core.sim.settings.SimulatorSettings")
        if settings is None:
            settings = SimulatorSettings(**options)
        elif not isinstance(settings, SimulatorSettings):
            raise ValueError(f"settings must be an srms_core.sim.settings.SimulatorSettings, "
                             f"got {type(settings).__name__}")
        elif options:
            settings = settings.replace(**options)
        self.arm = arm
        self.simulator_settings = settings
        self.integrator = GeneralizedAlpha(settings.rho_inf)
        self.modes_at_deg = settings.modes_at_deg if settings.modes_at_deg is not None else \
            angles_deg("modes_at_deg", arm.theta_deg)
        self.drives = Drives(settings.drive_params)
        self.current = SimulatorState(step=settings.step, max_step=settings.max_step)
        self.configs = Configurations(arm, settings, self.modes_at_deg, self.drives, self.integrator)
        self.inputs = Inputs(self.current, self.configs, self.drives)
        self.readout = Readout(arm, self.drives, self.current)
        self.stepper = Stepper(self.current, self.configs, self.drives, self.integrator, settings, self.readout)
        self.reset()

    # -- state and settings -----------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.current.time

    @property
    def step(self):
        """Fixed step [s] of the generalised-alpha method (None: error-controlled)."""
        return self.current.step

    @property
    def max_step(self) -> float:
        """Largest adaptive step [s]."""
        return self.current.max_step

    n_steps = property(lambda self: self.current.n_steps, doc="Steps taken.")
    n_rejected = property(lambda self: self.current.n_rejected, doc="Steps rejected.")
    n_rhs = property(lambda self: self.current.n_rhs, doc="Right-hand sides / Newton residuals.")
    n_damped = property(lambda self: self.current.n_damped, doc="Steps of the damped Newton fallback.")

    @property
    def model(self) -> ReducedModel:
        """The reduced model of the current brake configuration."""
        return self.current.model

    @property
    def locked(self) -> tuple:
        """Current brake states (3 bool, True = locked)."""
        return self.current.locked

    @property
    def mode_set_locked(self) -> tuple:
        """Brake states of the configuration whose exact modes are in use ('modes' basis)."""
        return self.current.key[1] if self.basis_kind == "modes" else self.current.locked

    @property
    def modal_labels(self) -> list:
        """Names of the elastic coordinates, link 1 first."""
        return list(self.current.model.basis.labels)

    @property
    def mode_resolution(self) -> str:
        """'auto' (max_frequency None: the resolved modes follow the run's inputs) or 'cap'."""
        return self.simulator_settings.mode_resolution

    @property
    def cutoff_frequency(self) -> float:
        """The cut-off in force [rad/s] (``max_frequency``, or the default 30 rad/s if None)."""
        return self.simulator_settings.cutoff

    @property
    def unresolved_excited_modes(self) -> list:
        """Modes the run's inputs excited (those the rule of :mod:`srms_core.sim.participation`
        resolves: weighted shares beyond STEP_PARTICIPATION_TOL for a step-like input,
        SMOOTH_PARTICIPATION_TOL for a smooth one) that the step control left unresolved, above the user's ``max_frequency`` cap (or, with the automatic choice,
        above the basis's limit): [{'frequency_rad_s', 'share'}], empty if none."""
        return [{"frequency_rad_s": w, "share": s} for w, s in sorted(self.current.unresolved.items())]

    def settings(self) -> dict:
        """The model and integration settings (JSON-ready, for reports; ``max_frequency_rad_s``
        is the cut-off in force, ``mode_resolution`` says whether it is a cap)."""
        return {"basis": self.basis_kind, "max_frequency_rad_s": self.cutoff_frequency,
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
        did not converge: across a servo's saturation knee, after a torque step), and the
        energy ledger's largest excess of the energy over its start and the drives' work and
        the largest energy it removed, relative to its scale (:mod:`srms_core.sim.energy_ledger`;
        the excess None where the ledger never applied)."""
        x = self.current.energy_excess
        return {"steps": int(self.n_steps), "rejected_steps": int(self.n_rejected),
                "rhs_evaluations": int(self.n_rhs), "jacobians": int(self.integrator.n_jacobians),
                "damped_newton_steps": int(self.n_damped), "energy_excess": None if x is None else float(x),
                "energy_removed": float(self.current.energy_removed),
                "unresolved_excited_modes": len(self.current.unresolved)}

    def reset(self) -> None:
        """Back to t = 0: the arm's brakes and joint angles, at rest, undeformed,
        drives off ('none')."""
        self.configs.reset(self.current)

    # -- time integration and readout (srms_core.sim.stepping, srms_core.sim.readout) -------
    def advance(self, dt: float, sample_times=None):
        """Integrate ``dt`` >= 0 seconds with the present inputs; the list of
        :class:`SimState` at the increasing ``sample_times`` in (t, t + dt] [s], or None
        (:meth:`srms_core.sim.stepping.Stepper.advance`)."""
        return self.stepper.advance(dt, sample_times)

    def history(self, dt: float, sample_times) -> History:
        """:meth:`advance` with the states at ``sample_times`` as one :class:`History` of
        arrays (the same numbers; no snapshot object per sample: for long series)."""
        if sample_times is None:
            raise ValueError("history: sample_times must be increasing times in (t, t + dt] s, got None")
        return self.stepper.advance(dt, sample_times, history=True)

    def state(self) -> SimState:
        """The current :class:`SimState`."""
        return self.readout.state()

    # -- inputs (srms_core.sim.inputs.Inputs documents each) --------------------------------
    def set_locked(self, j, locked) -> None:
        """Apply (``locked=True``) or release joint ``j``'s brake (j in 0..2); applying
        holds the current joint angle (:meth:`Inputs.set_locked`)."""
        self.inputs.set_locked(j, locked)

    def set_command(self, j, mode: str, value: float = 0.0, ramp: float = 0.0) -> None:
        """Drive command of joint ``j`` (0..2): ``mode`` 'effort' [N m], 'velocity'
        [rad/s], 'position' [rad] or 'none'; ``ramp`` [s]: a first-order hold to the new
        value (:meth:`Inputs.set_command`)."""
        self.inputs.set_command(j, mode, value, ramp)

    def set_commands(self, commands, ramp: float = 0.0) -> None:
        """Several commands [(j, mode, value)] at once, all or nothing (:meth:`Inputs.set_commands`)."""
        self.inputs.set_commands(commands, ramp)

    def set_profile(self, j, mode: str, profile) -> None:
        """A time-varying setpoint (:mod:`srms_core.reduced.profiles`) for joint ``j``."""
        self.inputs.set_profile(j, mode, profile)

    def set_profiles(self, profiles) -> None:
        """Several time-varying setpoints [(j, mode, profile)] at once, all or nothing
        (:meth:`Inputs.set_profiles`)."""
        self.inputs.set_profiles(profiles)

    @property
    def drive_modes(self) -> tuple:
        """Drive mode of each joint (3 str: 'effort', 'velocity', 'position' or 'none');
        a locked joint keeps its mode, idle until the release."""
        return tuple(self.drives.mode)

    @property
    def drive_setpoints(self) -> np.ndarray:
        """Commanded targets (3,) [N m, rad/s or rad by mode]: a profile's value at its
        last definition time (a ramp's end value)."""
        return self.drives.value

    def drive_torques(self) -> np.ndarray:
        """Torques (3,) [N m] the drives apply now (zero on locked joints and 'none')."""
        return self.inputs.drive_torques()

    def check_command(self, j, mode: str, value: float = 0.0) -> None:
        """ValueError unless the command is within the drive limits (nothing applied)."""
        self.drives.check(j, mode, value)

    def set_step(self, step=None, max_step=None) -> None:
        """Fixed step [s] of the generalised-alpha method (None: adaptive) and the
        largest adaptive step [s]; takes effect at the next step."""
        self.inputs.set_step(step, max_step)

    def set_modal(self, values, rates=None) -> None:
        """Set the elastic coordinates (k,) (and rates (k,), default unchanged), link 1 first."""
        self.inputs.set_modal(values, rates)

    def excite_mode(self, amplitude: float, mode: int = 0) -> None:
        """Displace the arm (at rest) along flexible mode ``mode`` (0-based) of the
        linearised model at the current joint angles (:meth:`Inputs.excite_mode`)."""
        self.inputs.excite_mode(amplitude, mode)

    def set_static_load(self, force) -> None:
        """Start from rest in the static deflection under a force (2,) [N] at the
        payload centre G, Shuttle frame (:meth:`Inputs.set_static_load`)."""
        self.inputs.set_static_load(force)


for _attribute, _field in SETTING_ATTRIBUTES.items():
    setattr(Simulator, _attribute, property(lambda self, f=_field: getattr(self.simulator_settings, f),
                                            doc=f"The setting ``{_field}`` (:class:`SimulatorSettings`)."))

del _attribute, _field
