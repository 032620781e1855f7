"""The simulator's state and what it returns: :class:`SimulatorState`, the one mutable state
a :class:`srms_core.sim.simulator.Simulator` owns and its collaborators (configurations,
inputs, stepping, readout) receive; the snapshot :class:`SimState` it returns and the failure
:class:`IntegrationError` (both re-exported by :mod:`srms_core.sim.simulator`)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SimulatorState", "SimState", "History", "IntegrationError"]


class IntegrationError(RuntimeError):
    """The integration failed (the simulator keeps its last good state)."""


@dataclass(eq=False)
class SimulatorState:
    """Everything of a running simulation that changes (SI units, radians).

    The current brake configuration (``key``, ``locked``, ``model``, ``C``, ``eq``) changes
    together through :class:`srms_core.sim.configuration.Configurations`; the integrator's
    state (``q``, ``v``, ``qdd``, ``a``) at ``time`` through the stepping.

    Attributes
    ----------
    time : float [s]
    q, v, qdd : ndarray (nq,)
        Coordinates of the current model (Shuttle pose on the free base, joint angles,
        elastic coordinates), their rates and accelerations q''.
    a : ndarray (nq,)
        The generalised-alpha method's algorithmic acceleration.
    held : ndarray (3,) [rad]
        Held joint angles: the joint springs act about them (a brake holds the angle at
        which it engaged).
    locked : tuple of 3 bool
        Brake states (True = locked).
    key : tuple
        The configuration: (brake states, brake states of the mode set in use).
    model : ReducedModel
        The reduced model of the configuration.
    C : ndarray (nq, nq) or None
        Its modal damping matrix (None: undamped).
    eq : Equations
        The equations of motion of the configuration (:mod:`srms_core.sim.equations`).
    modal : tuple
        The error modes at the present joint angles
        (:meth:`srms_core.sim.configuration.Configurations.error_modes`).
    step : float [s] or None
        Fixed step of the generalised-alpha method (None: error-controlled).
    max_step : float [s]
        Largest adaptive step.
    h : float [s] or None
        The adaptive step to try next (None: an initial one).
    solver, solver_stop
        The reference method's scipy solver kept alive across calls, and its end time.
    omega_max : dict
        The reference method's highest model frequency [rad/s] by (configuration, angles).
    n_steps, n_rejected, n_rhs, n_damped : int
        Statistics: steps, rejected steps, residual evaluations, damped Newton steps.
    ledger : ndarray (4,) or None
        The energy ledger (:mod:`srms_core.sim.energy_ledger`; None: anchored anew at the
        next interval it applies to).
    energy_excess : float or None
        The largest excess of the energy over its start and the drives' work that the ledger
        found at the end of an ``advance``, relative to its scale (None: never measured).
    energy_removed : float
        The largest energy the ledger removed over one of its stretches, relative to its scale.
    static_load : tuple of 2 floats [N] or None
        The static load a free vibration started from (an input of the mode resolution).
    spectra : dict
        Per joint, the largest vibration spectrum of its drive's profiles over the run
        (:func:`srms_core.sim.participation.input_spectrum`), which weights the modes' shares.
    spectra_version : int
        Raised whenever a spectrum rises (the error modes are chosen anew).
    before : tuple or None
        The drives (modes, profiles, torques) before a change of commands, until the change
        is noted (:meth:`srms_core.sim.inputs.Inputs.note_inputs`).
    unresolved : dict
        Excited modes left unresolved: frequency [rad/s, rounded to 0.1] -> largest share.
    """

    step: float | None = None
    max_step: float = 0.1
    time: float = 0.0
    q: np.ndarray = None
    v: np.ndarray = None
    qdd: np.ndarray = None
    a: np.ndarray = None
    held: np.ndarray = None
    locked: tuple = None
    key: tuple = None
    model: object = None
    C: np.ndarray = None
    eq: object = None
    modal: tuple = None
    h: float | None = None
    solver: object = None
    solver_stop: float | None = None
    omega_max: dict = field(default_factory=dict)
    n_steps: int = 0
    n_rejected: int = 0
    n_rhs: int = 0
    n_damped: int = 0
    ledger: np.ndarray | None = None
    energy_excess: float | None = None
    energy_removed: float = 0.0
    static_load: tuple | None = None
    spectra: dict = field(default_factory=dict)
    spectra_version: int = 0
    before: tuple | None = None
    unresolved: dict = field(default_factory=dict)
    q_ref_key: tuple = None
    q_ref_value: np.ndarray = None

    def q_ref(self) -> np.ndarray:
        """The model's rest coordinates at the held angles (cached: read every step)."""
        key = (id(self.model), np.asarray(self.held, dtype=float).tobytes())   # held changes in place
        if self.q_ref_key != key:
            self.q_ref_key, self.q_ref_value = key, self.model.q_reference(self.held)
        return self.q_ref_value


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
        Evaluated on first access (a node publishing joint states skips it).
    linear_momentum : ndarray (2,) [kg m/s]
    angular_momentum : float [kg m^2/s]
        About the inertial origin (O1's reference position).  Fixed base: evaluated
        on first access (the readout of long series skips it).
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
    locked: tuple
    _energies: object = field(repr=False, compare=False, default=None)
    _momentum: object = field(repr=False, compare=False, default=None)

    def _energy_pair(self):
        if callable(self._energies):
            T, V = self._energies()
            self._energies = (float(T), float(V))
        return self._energies

    @property
    def energy(self) -> float:
        T, V = self._energy_pair()
        return T + V

    @property
    def kinetic_energy(self) -> float:
        return self._energy_pair()[0]

    @property
    def potential_energy(self) -> float:
        return self._energy_pair()[1]

    @property
    def momentum_deferred(self) -> bool:
        """True while the momenta are still to be evaluated (fixed base, not yet read)."""
        return callable(self._momentum)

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


@dataclass(eq=False)
class History:
    """The states at a run's sample times as arrays, one row per sample (the fields of
    :class:`SimState`, stacked; SI units, radians): what
    :meth:`srms_core.sim.simulator.Simulator.history` returns, without a snapshot object per
    sample (``Simulator.advance`` returns the same rows as SimStates).

    Attributes
    ----------
    t : ndarray (n,) [s]
    theta, theta_dot, effort : ndarray (n, 3) [rad], [rad/s], [N m]
    modal, modal_dot : ndarray (n, k)
    modal_labels : list[str]
    tip_deflection, ee_tip_deflection : ndarray (n, 3) [m]
    shuttle_pose, shuttle_velocity : ndarray (n, 3) [m, m, rad], [m/s, m/s, rad/s]
    locked : tuple of 3 bool
    q, qd : ndarray (n, nq)
        The model's coordinates and rates.
    """

    t: np.ndarray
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
    locked: tuple
    q: np.ndarray
    qd: np.ndarray
    energies: object = field(repr=False, default=None)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def energy(self) -> np.ndarray:
        """Total energy [J] per sample (n,), evaluated on access."""
        return self.energies.energy(self.q, self.qd)
