"""What the simulator returns: the state snapshot :class:`SimState` and the
failure :class:`IntegrationError` (both re-exported by :mod:`srms_core.sim.simulator`)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SimState", "IntegrationError"]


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
        Evaluated on first access (35 us; a node publishing joint states skips it).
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
