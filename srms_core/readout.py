"""The simulator's readout: :class:`SimState` snapshots of states, vectorised over
samples, and the quintic Hermite interpolation of the samples between steps.

Energy: kinetic 1/2 q'^T M(q) q' plus the potential of the joint springs about
the held angles and of the links' bending (Eq. 27's K); joint efforts: drive
torque plus the joint spring's; deflections: the payload centre G and the
end-effector tip relative to the rigid arm at the same joint angles, in the
Shuttle body frame.
"""
from __future__ import annotations

import functools

import numpy as np

from .sim_state import SimState

__all__ = ["ReadoutMixin", "hermite"]


class ReadoutMixin:
    """State readout of :class:`srms_core.engine.Simulator` (its attributes: the
    current model ``_model``, equations ``_eq``, held angles ``_held``, drives,
    brakes ``_locked``, time and state ``_q``, ``_v``)."""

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
            Vp = m.potential_energy(q, self._held)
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


def hermite(q0, v0, a0, q1, v1, a1, h, s, cubic=None):
    """(q, q') at s in [0, 1] of a step of size h [s]: the quintic Hermite interpolant
    of (q, q', q'') at both ends (q0, v0, a0 and q1, v1, a1, (nq,) each; error
    O(h^6): the readout of energies between steps is as exact as the steps), and
    the cubic one of (q, q') for the components in the boolean mask ``cubic``
    (nq,) (joints under a stiff servo, whose accelerations alternate from step to
    step).  Returns (q (nq,), q' (nq,))."""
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
