"""The simulator's settings: :class:`SimulatorSettings`, the frozen, validated choice of basis,
mode resolution, damping and integrator that a :class:`srms_core.sim.simulator.Simulator`
is built from (``Simulator(arm, settings=SimulatorSettings(...))``; the simulator's keywords
build one).  Validated once, here, through :mod:`srms_core.model.validation`: a bad value
raises the ``ValueError`` that names the parameter, its range and its unit.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..model.validation import angles_deg, choice, integer, instance, number
from ..modes.craig_bampton import DEFAULT_MAX_FREQUENCY
from ..modes.ritz_basis import SHAPE_SOURCES
from ..reduced.joints import DriveParams, check_damping_ratio
from .error_modes import HIGH_MODE_DAMPING
from .reference_method import REFERENCE_SOLVERS

__all__ = ["SimulatorSettings", "BASES", "MODE_SETS", "METHODS", "DEFAULT_TOL"]

#: Shape bases of the reduced model (see :class:`srms_core.sim.simulator.Simulator`).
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


@dataclass(frozen=True)
class SimulatorSettings:
    """Model and integration settings of a :class:`srms_core.sim.simulator.Simulator`.

    Validated on construction (a ``method`` that names a scipy solver becomes
    ``method='reference'`` with that ``reference_solver``; ``rtol``/``atol`` None take the
    method's :data:`DEFAULT_TOL`); :meth:`replace` makes a validated copy.

    Attributes
    ----------
    basis : {'craig-bampton', 'modes', 'clamped-free'}
        Link shapes (see :mod:`srms_core.sim.simulator`).
    max_frequency : float > 0 [rad/s] or None
        None (default, ``mode_resolution`` 'auto'): the cut-off :data:`DEFAULT_MAX_FREQUENCY`
        (fixed-interface link modes below it enter the Craig-Bampton basis, the adaptive step
        resolves the modes below it) plus every mode above it that the run's inputs excite
        (:mod:`srms_core.sim.participation`, up to the basis's limit).  A number
        (``mode_resolution`` 'cap'): the cut-off and a cap; the excited modes above it stay
        unresolved (quasi-static) and are listed in ``Simulator.unresolved_excited_modes``.
        ``cutoff`` is the cut-off in force either way.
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
        Default :data:`srms_core.sim.error_modes.HIGH_MODE_DAMPING` (its measurement:
        docs/simulator-notes.md).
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
        defines the modal damping and the error norm (None: the arm's).
    mode_set : {'held', 'brakes'}
        'modes' basis: 'held' lets a joint under a rate or position servo take the
        locked configuration's modes.
    source : {'poly', 'exact', 'clamped-free'}, tol : float
        Shape representation of the 'modes' basis (polynomial tolerance, Section 6.2).
    """

    basis: str = "craig-bampton"
    max_frequency: float | None = None
    modes_per_link: int = 1
    foreshortening: bool = True
    damping_ratio: float = 0.0
    method: str = "generalized-alpha"
    step: float | None = None
    rho_inf: float = 0.98
    rtol: float | None = None
    atol: float | None = None
    max_step: float = 0.1
    reference_solver: str = "DOP853"
    drive_params: DriveParams | None = None
    modes_at_deg: tuple | None = None
    mode_set: str = "held"
    source: str = "poly"
    tol: float = 1e-3
    high_mode_damping: float = HIGH_MODE_DAMPING

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        choice("basis", self.basis, BASES)
        put("modes_per_link", int(integer("modes_per_link", self.modes_per_link, 1, 40)))
        method, solver = self.method, self.reference_solver
        if method in REFERENCE_SOLVERS:
            method, solver = "reference", method
        choice("method", method, METHODS + REFERENCE_SOLVERS)
        choice("reference_solver", solver, REFERENCE_SOLVERS)
        put("method", method)
        put("reference_solver", solver)
        choice("source", self.source, SHAPE_SOURCES)
        choice("mode_set", self.mode_set, MODE_SETS)
        if not isinstance(self.foreshortening, (bool, np.bool_)):
            raise ValueError(f"foreshortening must be a boolean, got {self.foreshortening!r}")
        if self.max_frequency is not None:
            put("max_frequency", number("max_frequency", self.max_frequency, 0.0, 1e9, low_open=True, unit="rad/s"))
        put("foreshortening", bool(self.foreshortening))
        put("damping_ratio", check_damping_ratio(self.damping_ratio))
        put("high_mode_damping", number("high_mode_damping", self.high_mode_damping, 0.0, 10.0, unit="1"))
        r0, a0 = DEFAULT_TOL[method]
        put("rtol", number("rtol", r0 if self.rtol is None else self.rtol, 0.0, 0.1, low_open=True, unit="1"))
        put("atol", number("atol", a0 if self.atol is None else self.atol, 0.0, 1.0, low_open=True,
                           unit="state units"))
        put("step", None if self.step is None else number("step", self.step, 0.0, 10.0, low_open=True, unit="s"))
        put("max_step", number("max_step", self.max_step, 0.0, 10.0, low_open=True, unit="s"))
        put("rho_inf", number("rho_inf", self.rho_inf, 0.0, 1.0, unit="1"))
        if self.modes_at_deg is not None:
            put("modes_at_deg", angles_deg("modes_at_deg", self.modes_at_deg))
        if self.drive_params is not None:
            instance("drive_params", self.drive_params, DriveParams)

    @property
    def mode_resolution(self) -> str:
        """'auto' (``max_frequency`` None: the resolved modes follow the run's inputs) or
        'cap' (a user's ``max_frequency``)."""
        return "auto" if self.max_frequency is None else "cap"

    @property
    def cutoff(self) -> float:
        """The cut-off in force [rad/s]: ``max_frequency``, or DEFAULT_MAX_FREQUENCY if None."""
        return DEFAULT_MAX_FREQUENCY if self.max_frequency is None else self.max_frequency

    def replace(self, **changes) -> SimulatorSettings:
        """A validated copy with ``changes`` (field names as keywords)."""
        return dataclasses.replace(self, **changes)
