"""Joints of the reduced model: brakes, drives, modal damping, mode-set switching.

Brakes
------
A locked joint is a torsional spring lambda_j (``joints.locked_stiffness``) about
the *held* angle, the joint angle at the moment the brake was applied; an
unlocked joint keeps its small residual stiffness (``joints.unlocked_stiffness``)
about the last held angle and carries the reflected gear inertia Ig_j on its
relative rotation rate (``joints.gear_inertia``), see :mod:`srms_core.reduced.tangent_model`.

Switching a brake changes the mode set (the exact modes of 1-0-1 are not those
of 1-1-1).  :func:`carry_over` keeps the state continuous: joint angles, Shuttle
pose and all their rates are unchanged, and the elastic state is carried onto the
new shapes by least squares: with A_old, A_new the displacements of the arm's
mass points per unit modal coordinate (link elements, payload centre G, payload
rotation; :meth:`srms_core.reduced.tangent_model.ReducedModel.deflection_jacobian`) and W their
masses / inertia,

    eta_new = argmin || W^1/2 (A_new eta_new - A_old eta_old) ||^2,  same for the rates,

i.e. the deflection shape is projected in the kinetic-energy metric, so that the
payload (which moves with the link tips and dominates the kinetic energy) keeps
its elastic displacement and rotation as closely as the new shapes allow.  It is
exact when the new shapes span the old deflection; otherwise the elastic and
kinetic energies change by the projection residual (with one mode per link,
typically a few per cent at a brake change; less with more modes).  For the free
base the Shuttle's velocity is then corrected so that the linear and angular
momentum are exactly those before the switch (a brake is internal).

The gear inertia Ig_j acts only while joint j is unlocked (:func:`gear_coupling`):
applying a brake stops the gear train, the brake absorbs its 1/2 Ig theta_dot^2 and
the joint goes on at its rate through the locked spring, which starts unloaded (the
held angle is the present one); releasing a brake couples the gear train, at rest
while the brake held it, to the joint rate: a plastic impact that keeps the
generalised momentum, (M + Ig e_j e_j^T) q'_+ = M q'_-, and loses
1/2 (q'_- - q'_+)^T M q'_- >= 0 (keeping q' instead would create 1/2 Ig theta_dot^2
at every release: a brake toggled every 10 ms under a small rate command pumped
the arm to 1e8 J).  The locked spring's energy 1/2 (lambda_locked - lambda_unlocked)
(theta - theta_held)^2 leaves with the brake.  So a switch never adds energy.

Drives (act only while the joint is unlocked; a locked joint's drive is idle and
its command is kept for the release)
-----------------------------------------------------------------------------
- ``'effort'``: constant torque tau [N m]; |tau| above the torque limit is a ValueError.
- ``'velocity'``: rate servo tau = sat(Kv (rate_cmd - theta_dot)) (the SRMS flies
  rate modes); |rate_cmd| above the rate limit is a ValueError.
- ``'position'``: PD tau = sat(Kp (theta_cmd - theta) - Kd theta_dot).
- ``'none'``: no torque (back-driven joint).
Servo outputs saturate at the torque limit (documented, not an error), smoothly
between 90 and 100 % of it (:func:`saturate`).

Modal damping (optional, default 0)
-----------------------------------
:func:`modal_damping_matrix`: C = M Phi diag(2 zeta omega_r) Phi^T M over the
flexible modes of the linearised reduced model (Eq. 28) at the mode set's
configuration: every such mode gets the damping ratio zeta there (approximately
elsewhere); rigid-body and mechanism modes are not damped and the damping forces
are internal (no force on the Shuttle pose), so momentum is conserved.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..model import validation
from ..model.yaml_reader import excerpt
from .profiles import Constant, Profile

__all__ = ["DRIVE_MODES", "DriveParams", "Drives", "saturate", "SATURATION_KNEE", "modal_damping_matrix",
           "carry_over", "gear_coupling", "projection_matrix", "check_joint", "check_damping_ratio"]

#: Drive modes of :meth:`Drives.set_command`.
DRIVE_MODES = ("effort", "velocity", "position", "none")


def check_joint(j) -> int:
    """Validate a joint index (0-based, 0..2)."""
    return validation.integer("joint index (0 = shoulder O1)", j, 0, 2)


def check_damping_ratio(zeta) -> float:
    """Validate a modal damping ratio, [0, 1)."""
    return validation.number("damping_ratio", zeta, 0.0, 1.0, high_open=True)


def _positive3(name, value, unit):
    """``value`` as a read-only float array (3,) of finite numbers > 0, or ValueError naming ``name``."""
    a = validation.floats(value, (3,))
    if a is None or np.any(a <= 0):
        raise ValueError(f"{name} must be 3 finite numbers > 0 [{unit}], got {excerpt(value)}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class DriveParams:
    """Drive limits and servo gains, one entry per joint (shoulder O1, elbow O2, wrist O3).

    The defaults are placeholders sized for the Section 5 payload (output-side
    inertias of about 9.5e6, 4.1e6, 8.8e5 kg m^2 about O1, O2, O3 with the arm
    straight): rate-servo time constants of about 2 s, position loops of about
    0.1 rad/s with damping ratio 0.9 (well below the arm's lowest flexible modes,
    0.17-1 rad/s, with which a faster loop couples); they are not SRMS data.

    Attributes
    ----------
    torque_limit : (3,) [N m]
    rate_limit : (3,) [rad/s]   largest accepted rate command
    rate_gain : (3,) [N m s/rad]   Kv
    position_kp : (3,) [N m/rad]
    position_kd : (3,) [N m s/rad]
    """

    torque_limit: np.ndarray = field(default_factory=lambda: np.array([1.0e4, 1.0e4, 1.0e4]))
    rate_limit: np.ndarray = field(default_factory=lambda: np.array([0.05, 0.05, 0.05]))
    rate_gain: np.ndarray = field(default_factory=lambda: np.array([5.0e6, 2.0e6, 5.0e5]))
    position_kp: np.ndarray = field(default_factory=lambda: np.array([1.0e5, 4.0e4, 9.0e3]))
    position_kd: np.ndarray = field(default_factory=lambda: np.array([1.7e6, 7.4e5, 1.6e5]))

    def __post_init__(self):
        units = {"torque_limit": "N m", "rate_limit": "rad/s", "rate_gain": "N m s/rad",
                 "position_kp": "N m/rad", "position_kd": "N m s/rad"}
        for name, unit in units.items():
            object.__setattr__(self, name, _positive3(name, getattr(self, name), unit))


#: Servo outputs are linear up to this fraction of the torque limit, then saturate smoothly.
SATURATION_KNEE = 0.9


def saturate(x: float, limit: float) -> tuple[float, float]:
    """(torque, d torque / d x) of a servo output x [N m] clamped to +-limit, with a
    smooth (C1) knee: linear up to SATURATION_KNEE * limit, then limit - (1 - knee)
    limit (1 - tanh(u)), u the excess in units of the last (1 - knee) limit.  The
    continuous slope lets Newton's method converge where a hard clamp would cycle."""
    knee = SATURATION_KNEE * limit
    ax = abs(x)
    if ax <= knee:
        return x, 1.0
    w = limit - knee
    th = math.tanh((ax - knee) / w)
    return math.copysign(knee + w * th, x), 1.0 - th * th


class Drives:
    """Commands of the three joint drives and the torques they produce.

    Each joint has a mode (:data:`DRIVE_MODES`) and a setpoint profile of time
    (:mod:`srms_core.reduced.profiles`: constant, ramp, table, bang-bang); the torque is
    evaluated at the time and state the integrator asks for.

    Parameters
    ----------
    params : DriveParams, optional
    """

    def __init__(self, params: DriveParams | None = None):
        self.params = params or DriveParams()
        self.mode = ["none"] * 3
        self.profile = [Constant(0.0) for _ in range(3)]

    @property
    def value(self) -> np.ndarray:
        """Setpoints (3,) at the profile's last definition time (the commanded target)."""
        return np.array([p.target if hasattr(p, "target") else p(math.inf) for p in self.profile])

    def check(self, j, mode: str, value: float = 0.0) -> tuple[int, str, float]:
        """Validate one command without applying it; returns (j, mode, value)."""
        j = check_joint(j)
        validation.choice("drive mode", mode, DRIVE_MODES)
        if mode == "none":
            return j, mode, 0.0
        p = self.params
        limit, unit, which = {"effort": (p.torque_limit[j], "N m", "torque_limit"),
                              "velocity": (p.rate_limit[j], "rad/s", "rate_limit"),
                              "position": (2.0 * math.pi, "rad", "2 pi")}[mode]
        value = validation.number(f"{mode} command for joint {j + 1} ({which})", value, -limit, limit, unit=unit)
        return j, mode, value

    def set_command(self, j, mode: str, value: float = 0.0) -> None:
        """Set joint ``j``'s drive (0..2): ``mode`` in DRIVE_MODES, constant ``value`` in
        N m (effort), rad/s (velocity), rad (position), ignored for 'none'."""
        j, mode, value = self.check(j, mode, value)
        self.mode[j] = mode
        self.profile[j] = Constant(value)

    def set_profile(self, j, mode: str, profile: Profile) -> None:
        """Set joint ``j``'s drive to a time-varying setpoint ``profile``; every value
        it takes must be within the limits of ``mode``."""
        if not isinstance(profile, Profile):
            raise ValueError(f"profile must be an srms_core.reduced.profiles.Profile, got {type(profile).__name__}")
        j, mode, _ = self.check(j, mode, 0.0)
        self.check(j, mode, profile.extreme())
        self.mode[j] = mode
        self.profile[j] = profile

    def breaks(self) -> tuple[list, list]:
        """(times where an active profile is not smooth, times where it jumps)."""
        br, jp = set(), set()
        for j in range(3):
            if self.mode[j] != "none":
                br.update(self.profile[j].breaks)
                jp.update(self.profile[j].jumps)
        return sorted(br), sorted(jp)

    def torque(self, t, theta, theta_dot, unlocked) -> np.ndarray:
        """Drive torques (3,) [N m] at time ``t`` [s], joint angles ``theta`` (3,) [rad]
        and rates ``theta_dot`` (3,) [rad/s]; zero on locked joints (``unlocked`` (3,) bool)."""
        return self.torque_and_gains(t, theta, theta_dot, unlocked)[0]

    def torque_and_gains(self, t, theta, theta_dot, unlocked):
        """(tau (3,) [N m], d tau / d theta (3,) [N m/rad], d tau / d theta_dot (3,)
        [N m s/rad]); the gains are zero where the output is clamped."""
        p = self.params
        tau, kth, kd = np.zeros(3), np.zeros(3), np.zeros(3)
        for j in range(3):
            m = self.mode[j]
            if not unlocked[j] or m == "none":
                continue
            v = self.profile[j](t)
            if m == "effort":
                tau[j] = v
                continue
            if m == "velocity":
                tj, kj, dj = p.rate_gain[j] * (v - theta_dot[j]), 0.0, -p.rate_gain[j]
            else:
                tj = p.position_kp[j] * (v - theta[j]) - p.position_kd[j] * theta_dot[j]
                kj, dj = -p.position_kp[j], -p.position_kd[j]
            tau[j], slope = saturate(tj, p.torque_limit[j])
            kth[j], kd[j] = slope * kj, slope * dj
        return tau, kth, kd

    def torques(self, ts, theta, theta_dot, unlocked) -> np.ndarray:
        """Drive torques (n, 3) [N m] at the times ``ts`` (n,) [s] and states ``theta``,
        ``theta_dot`` (n, 3) [rad, rad/s], vectorised over the samples: the same numbers
        as :meth:`torque` at each sample (the profiles' ``values``; the servo outputs
        beyond the saturation knee go through :func:`saturate` one by one)."""
        p = self.params
        ts = np.asarray(ts, dtype=float)
        theta, theta_dot = np.asarray(theta, dtype=float), np.asarray(theta_dot, dtype=float)
        tau = np.zeros((len(ts), 3))
        for j in range(3):
            m = self.mode[j]
            if not unlocked[j] or m == "none":
                continue
            v = self.profile[j].values(ts)
            if m == "effort":
                tau[:, j] = v
                continue
            if m == "velocity":
                x = p.rate_gain[j] * (v - theta_dot[:, j])
            else:
                x = p.position_kp[j] * (v - theta[:, j]) - p.position_kd[j] * theta_dot[:, j]
            tau[:, j] = x
            for i in np.flatnonzero(np.abs(x) > SATURATION_KNEE * p.torque_limit[j]):
                tau[i, j] = saturate(float(x[i]), p.torque_limit[j])[0]
        return tau

    def is_feedback(self) -> bool:
        """True when some drive depends on the state (servo modes)."""
        return any(m in ("velocity", "position") for m in self.mode)


def modal_damping_matrix(model, zeta: float, theta=None):
    """Damping matrix C giving every flexible mode of the linearised model (Eq. 28,
    at joint angles ``theta`` [rad], default the mode set's configuration) the ratio
    ``zeta``; None for zeta = 0.

    Rows/columns of the Shuttle pose are zero (internal damping: momentum is
    conserved). Shape (nq, nq).
    """
    zeta = check_damping_ratio(zeta)
    if zeta == 0.0:
        return None
    if theta is None:
        theta = np.radians(model.basis.modes_at_deg)
    K, M = model.linearise(theta)
    lam, V = scipy.linalg.eigh(K, M)
    k = model.n_near_zero()
    w = np.sqrt(np.clip(lam[k:], 0.0, None))
    B = M @ V[:, k:]
    C = (B * (2.0 * zeta * w)) @ B.T
    nb = model.layout.nb
    C[:nb, :] = 0.0
    C[:, :nb] = 0.0
    return 0.5 * (C + C.T)


def carry_over(old_model, new_model, q, qd) -> tuple[np.ndarray, np.ndarray]:
    """Map the state (q, q') of ``old_model`` onto ``new_model`` (another brake
    configuration, same base): pose, joint angles and their rates unchanged; the
    modal coordinates and rates by the least-squares projection of the current
    deflection onto the new shapes in the kinetic-energy metric (see the module
    docstring).

    Returns
    -------
    (q_new (nq_new,), qd_new (nq_new,))
    """
    if old_model.free != new_model.free:
        raise ValueError("carry_over: both models need the same base")
    lo, ln = old_model.layout, new_model.layout
    qn, qdn = np.zeros(new_model.nq), np.zeros(new_model.nq)
    qn[:ln.nb + 3] = q[:lo.nb + 3]
    qdn[:ln.nb + 3] = qd[:lo.nb + 3]
    P = projection_matrix(old_model, new_model, qn)
    io = np.concatenate([lo.eta1, lo.eta2])
    inew = np.concatenate([ln.eta1, ln.eta2])
    qn[inew] = P @ q[io]
    qdn[inew] = P @ qd[io]
    if new_model.free:
        # a brake is internal: restore the linear and angular momentum exactly by a
        # correction of the Shuttle's velocity (the projection changes them slightly)
        Cn = new_model.charge_matrix(qn)
        qdn[:3] += np.linalg.solve(Cn[:, :3], old_model.charge_matrix(q) @ qd - Cn @ qdn)
    return qn, qdn


def gear_coupling(model, q, qd, released) -> np.ndarray:
    """Rates q' (nq,) just after the brakes ``released`` (3 bool) of ``model`` (the
    configuration after the switch, in its coordinates) were released at (q, q'):
    the gear train of a released joint was at rest under its brake and is coupled to
    the joint rate by a plastic impact that keeps the generalised momentum,

        M(q) q'_+ = M(q) q'_- - sum_{j released} Ig_j theta_j'_- e_j,

    so the kinetic energy does not grow (it falls by 1/2 (q'_- - q'_+)^T M q'_-).  The
    impulse is internal to the joint (Ig is on the relative rotation only): the
    Shuttle's momenta are unchanged.  Unchanged q' when nothing is released or the
    released joints carry no gear inertia."""
    released = np.asarray(released, dtype=bool)
    th = model.layout.theta
    Ig = np.where(released, model.Ig, 0.0)
    if not np.any(Ig > 0.0):
        return np.array(qd, dtype=float)
    M = model.mass_matrix(q)
    p = M @ qd
    p[th] -= Ig * qd[th]
    return scipy.linalg.solve(M, p, assume_a="pos")


def projection_matrix(old_model, new_model, q_rigid) -> np.ndarray:
    """P (k_new, k_old): eta_new = P eta_old minimises the kinetic-energy-weighted
    distance sum_points m |d_new - d_old|^2 (+ Ip dphi^2) between the elastic
    displacements of the arm's mass points (link elements, payload centre and
    rotation), with the Jacobians of both models at the undeformed configuration
    ``q_rigid`` (joint angles and pose kept, deflection zero)."""
    q0 = np.array(q_rigid, dtype=float)
    lay = new_model.layout
    q0[lay.eta1] = 0.0
    q0[lay.eta2] = 0.0
    An, w = new_model.deflection_jacobian(q0)
    qo = np.zeros(old_model.nq)
    qo[:old_model.layout.nb + 3] = q0[:lay.nb + 3]
    Ao, _ = old_model.deflection_jacobian(qo)
    sw = np.sqrt(w)[:, None]
    P, *_ = np.linalg.lstsq(sw * An, sw * Ao, rcond=None)
    return P
