"""Undeformed geometry of the arm: the one place that turns joint angles into the
positions of the joints, the end-effector tip and the payload centre.

Frames and symbols as in ``msg_docs/model.md``: planar, angles [rad] from the x
axis, lengths [m].  With the unit vectors E(a) = (cos a, sin a) along and
N(a) = (-sin a, cos a) normal to a direction a, the rigid arm at joint angles
theta = (theta1, theta2, theta3) and Shuttle attitude phi is::

    alpha1 = phi + theta1,  alpha2 = alpha1 + theta2,  alpha3 = alpha2 + theta3
    O1 = (X, Y) - dy E(phi)                (the shoulder; the base frame's origin)
    O2 = O1 + L1 E(alpha1),  O3 = O2 + L2 E(alpha2)
    end-effector tip = O3 + L3 E(alpha3),  G = O3 + (L3 + a) E(alpha3)

The deflected arm adds the elastic terms to these (the reduced model's chain
kinematics, :mod:`srms_core.reduced.kinematics`; the exact modes' outline,
:mod:`srms_core.sim.outline`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arm import ArmModel

__all__ = ["unit_vectors", "absolute_angles", "shoulder_position", "RigidArm", "rigid_arm", "to_base_frame"]


def unit_vectors(angle):
    """(E, N) of ``angle`` [rad]: E = (cos, sin) along it, N = (-sin, cos) normal to it.

    Parameters
    ----------
    angle : float or ndarray, shape (...)

    Returns
    -------
    E, N : ndarray, shape (2,) for a scalar angle, else (..., 2)
    """
    if np.ndim(angle) == 0:
        c, s = math.cos(angle), math.sin(angle)
        return np.array([c, s]), np.array([-s, c])
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)


def absolute_angles(theta, phi=0.0) -> np.ndarray:
    """alpha = (alpha1, alpha2, alpha3) [rad] of links 1, 2 and the end effector:
    ``phi`` plus the joint angles ``theta`` (..., 3) [rad] summed from the shoulder,
    in that order (so phi = 0 gives ``np.cumsum(theta)`` exactly). Shape (..., 3)."""
    theta = np.asarray(theta, dtype=float)
    phi = np.broadcast_to(np.asarray(phi, dtype=float), theta.shape[:-1])
    return np.cumsum(np.concatenate([phi[..., None], theta], axis=-1), axis=-1)[..., 1:]


def shoulder_position(arm: ArmModel, pose) -> np.ndarray:
    """O1 [m] of the Shuttle pose ``pose`` (..., 3) = (X, Y, phi) of its centre of mass
    [m, m, rad] (free base): (X, Y) - dy E(phi). Shape (..., 2)."""
    pose = np.asarray(pose, dtype=float)
    return pose[..., :2] - arm.dy * unit_vectors(pose[..., 2])[0]


@dataclass(frozen=True)
class RigidArm:
    """Points of the undeformed arm [m, rad]; leading axes (...) those of the angles.

    Attributes
    ----------
    joints : ndarray, shape (..., 3, 2)
        O1, O2, O3.
    end_effector_tip : ndarray, shape (..., 2)
        O3 + L3 E(alpha3).
    payload_centre : ndarray, shape (..., 2)
        G = O3 + (L3 + a) E(alpha3).
    alpha : ndarray, shape (..., 3)
        Absolute angles of link 1, link 2 and the end effector.
    """

    joints: np.ndarray
    end_effector_tip: np.ndarray
    payload_centre: np.ndarray
    alpha: np.ndarray

    def centre_lines(self, arm: ArmModel, n: int) -> tuple[tuple, tuple]:
        """Samples of the links' centre lines (one configuration): ((link 1 (n, 2),
        link 2 (n, 2)), (x1 (n,), x2 (n,))), x from the root joint [m]."""
        xs = (np.linspace(0.0, arm.L1, n), np.linspace(0.0, arm.L2, n))
        lines = tuple(self.joints[k] + np.outer(xs[k], unit_vectors(self.alpha[k])[0]) for k in range(2))
        return lines, xs


def rigid_arm(arm: ArmModel, theta, phi=0.0, origin=None) -> RigidArm:
    """The undeformed arm at joint angles ``theta`` (..., 3) [rad].

    Parameters
    ----------
    arm : ArmModel
        Lengths L1, L2, L3 and the payload offset a.
    theta : array_like, shape (..., 3)
    phi : float or array_like, shape (...)
        Attitude of the Shuttle [rad] (0: the base frame).
    origin : array_like, shape (..., 2), optional
        Position of O1 (default the origin).
    """
    alpha = absolute_angles(theta, phi)
    E = unit_vectors(alpha)[0]                                  # (..., 3, 2)
    o1 = np.zeros(alpha.shape[:-1] + (2,)) if origin is None else np.asarray(origin, dtype=float)
    o2 = o1 + arm.L1 * E[..., 0, :]
    o3 = o2 + arm.L2 * E[..., 1, :]
    return RigidArm(joints=np.stack([o1, o2, o3], axis=-2), end_effector_tip=o3 + arm.L3 * E[..., 2, :],
                    payload_centre=o3 + (arm.L3 + arm.a) * E[..., 2, :], alpha=alpha)


def to_base_frame(points, origin, phi: float) -> np.ndarray:
    """Inertial points (..., 2) [m] in the Shuttle body frame of attitude ``phi`` [rad]
    with its origin at ``origin`` (2,) (O1): R(-phi) (p - origin). Shape (n, 2)."""
    c, s = math.cos(phi), math.sin(phi)
    return (np.atleast_2d(points) - origin) @ np.array([[c, s], [-s, c]]).T
