"""Independent rigid-link reference: the arm with EI -> inf (tests only).

Written from the physics of ``msg_docs/model.md`` (no ``srms_core`` internals besides
the parameter container): links 1 and 2 are rigid bars (mass m L, centre of mass at
L / 2, inertia m L^3 / 12 about it), the end effector and payload one rigid body
(mass Mp, inertia Ip about G), the Shuttle (free base) a rigid body at CM_S. The
coordinates are the small relative joint rotations r1, r2, r3 (and X, Y, phi_S of the
Shuttle's centre of mass for a free base); absolute rotations phi_1 = phi_S + r1,
phi_2 = phi_1 + r2, phi_P = phi_2 + r3. A point P of a body with reference point O
moves by u(O) + phi z x (P - O). Joint j carries the spring joint_stiffness[j] and
the gear inertia joint_inertia[j] on r_j. The natural frequencies are the square
roots of the eigenvalues of K x = omega^2 M x.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg


def _cross_z(p):
    """Matrix of phi -> phi z x p (2,)."""
    return np.array([-p[1], p[0]])


def rigid_frequencies(arm) -> np.ndarray:
    """All natural frequencies of the rigid-link arm, ascending [rad/s] (3 for a fixed
    base, 6 for a free one, whose first three are the rigid-body zeros)."""
    free = arm.base == "free"
    n = 6 if free else 3
    o = 3 if free else 0
    alpha = np.cumsum(np.asarray(arm.theta, dtype=float))
    e = [np.array([np.cos(a), np.sin(a)]) for a in alpha]
    O1 = np.zeros(2)
    O2 = O1 + arm.L1 * e[0]
    O3 = O2 + arm.L2 * e[1]
    G = O3 + (arm.L3 + arm.a) * e[2]
    I = np.eye(n)
    if free:
        cms = np.array([arm.dy, 0.0])
        phi_s = I[2]
        u_cms = np.vstack([I[0], I[1]])                       # (2, n)
        u_o1 = u_cms + np.outer(_cross_z(O1 - cms), phi_s)
    else:
        phi_s = np.zeros(n)
        u_o1 = np.zeros((2, n))
    r = [I[o], I[o + 1], I[o + 2]]
    phi1 = phi_s + r[0]
    phi2 = phi1 + r[1]
    phi_p = phi2 + r[2]
    u_o2 = u_o1 + np.outer(_cross_z(O2 - O1), phi1)
    u_o3 = u_o2 + np.outer(_cross_z(O3 - O2), phi2)
    bodies = [  # (translation rows of the centre of mass, rotation row, mass, inertia about it)
        (u_o1 + np.outer(_cross_z(0.5 * (O2 - O1)), phi1), phi1, arm.m1 * arm.L1, arm.m1 * arm.L1**3 / 12),
        (u_o2 + np.outer(_cross_z(0.5 * (O3 - O2)), phi2), phi2, arm.m2 * arm.L2, arm.m2 * arm.L2**3 / 12),
        (u_o3 + np.outer(_cross_z(G - O3), phi_p), phi_p, arm.Mp, arm.Ip),
    ]
    if free:
        bodies.append((u_cms, phi_s, arm.Ms, arm.Is))
    M = np.zeros((n, n))
    for u, phi, m, J in bodies:
        M += m * u.T @ u + J * np.outer(phi, phi)
    lam = np.asarray(arm.joint_stiffness, dtype=float)
    ig = np.asarray(arm.joint_inertia, dtype=float)
    K = np.zeros((n, n))
    for j in range(3):
        K += lam[j] * np.outer(r[j], r[j])
        M += ig[j] * np.outer(r[j], r[j])
    d = 1.0 / np.sqrt(np.diag(M))
    w2 = scipy.linalg.eigh(K * np.outer(d, d), M * np.outer(d, d), eigvals_only=True)
    return np.sqrt(np.clip(w2, 0.0, None))
