"""The simulator's readout: :class:`SimState` snapshots of states, vectorised over
samples, and the quintic Hermite interpolation of the samples between steps.

Energy: kinetic 1/2 q'^T M(q) q' plus the potential of the joint springs about
the held angles and of the links' bending (Eq. 27's K); joint efforts: drive
torque plus the joint spring's; deflections: the payload centre G and the
end-effector tip relative to the rigid arm at the same joint angles, in the
Shuttle body frame.
"""
from __future__ import annotations

import contextlib
import functools
import gc

import numpy as np

from . import fast_step
from .state import History, SimState

__all__ = ["Readout", "hermite", "QUINTIC", "CUBIC"]


class Readout:
    """State readout of :class:`srms_core.sim.simulator.Simulator`: snapshots of its
    :class:`srms_core.sim.state.SimulatorState` ``st`` (the current model, equations,
    held angles, brakes, time and state).

    Parameters
    ----------
    arm : ArmModel
    drives : srms_core.reduced.joints.Drives
    st : SimulatorState
    """

    def __init__(self, arm, drives, st):
        self.arm, self.drives, self.st = arm, drives, st

    def state(self) -> SimState:
        """The current :class:`SimState`."""
        st = self.st
        return self.states(np.array([st.time]), st.q[None], st.v[None])[0]

    def history(self, ts, Q, V) -> History:
        """The :class:`History` (arrays) at times ts (n,) with coordinates Q, V (n, nq)."""
        st = self.st
        m, eq = st.model, st.eq
        lay = m.layout
        arm = self.arm
        Qc, Vc = np.array(Q, dtype=float), np.array(V, dtype=float)        # fresh: the rows are views
        TH, THD = Qc[:, lay.theta], Vc[:, lay.theta]
        tau = self.drives.torques(ts, TH, THD, eq.unlocked)          # (n, 3), all samples at once
        tau -= m.lam * (TH - st.held)
        kin = m.kinematics(Qc)
        n = len(ts)
        if m.free:
            phi = Qc[:, 2]
            pose, vel = Qc[:, :3].copy(), Vc[:, :3].copy()
        else:
            phi = np.zeros(n)
            pose = np.tile([arm.dy, 0.0, 0.0], (n, 1))
            vel = np.zeros((n, 3))
        c, s = np.cos(phi), np.sin(phi)

        def body(v):
            return np.column_stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], np.zeros(n)])

        idx = np.concatenate([lay.eta1, lay.eta2])
        return History(np.asarray(ts, dtype=float).copy(), TH, THD, tau, Qc[:, idx], Vc[:, idx],
                       list(m.basis.labels), body(kin["G"] - kin["G_rigid"]), body(kin["ee"] - kin["ee_rigid"]),
                       pose, vel, st.locked, Qc, Vc, _Energies(m, eq, np.array(st.held, dtype=float)))

    def states(self, ts, Q, V) -> list:
        """SimStates at times ts (n,) with coordinates Q, V (n, nq), vectorised (the rows of
        :meth:`history`)."""
        hist = self.history(ts, Q, V)
        out = []
        with _collection_paused():
            hist.energies.snapshots(out, hist)
        return out


class _Energies:
    """The energies and momenta of one configuration's model at given (q, q'): deferred per
    :class:`SimState` (evaluated on first access), or for a whole :class:`History`."""

    def __init__(self, m, eq, held):
        self.m, self.eq, self.held = m, eq, held

    def at(self, q, qd):
        """((T, V), (P (2,), H)) now on the free base (its momenta need M(q)); on the fixed base
        two callables (both on first access)."""
        m = self.m
        if m.free:
            M = m.mass_matrix(q)
            ch = self.eq.charges(q, M, qd)
            return (float(0.5 * qd @ M @ qd), m.potential_energy(q, self.held)), (ch[:2], float(ch[2]))
        return functools.partial(m.energy, q, qd, self.held), functools.partial(m.momentum, q, qd)

    def snapshots(self, out, h):
        """Append the SimStates of the rows of History ``h`` to ``out``."""
        rows = zip(h.t.tolist(), h.theta, h.theta_dot, h.effort, h.modal, h.modal_dot, h.tip_deflection,
                   h.ee_tip_deflection, h.shuttle_pose, h.shuttle_velocity, h.q, h.qd)   # row views
        labels, locked, at = h.modal_labels, h.locked, self.at
        for t, th, thd, ef, mo, mod, tg, tee, po, ve, q, qd in rows:
            energies, mom = at(q, qd)
            out.append(SimState(t, th, thd, ef, mo, mod, labels, tg, tee, po, ve, locked, energies, mom))

    def energy(self, Q, V) -> np.ndarray:
        """Total energy [J] at the rows of Q, V (n, nq)."""
        out = np.empty(len(Q))
        for i, (q, qd) in enumerate(zip(Q, V)):
            E, _ = self.at(q, qd)
            T, P = (E() if callable(E) else E)
            out[i] = T + P
        return out


@contextlib.contextmanager
def _collection_paused():
    """Python's cyclic garbage collector paused (and restored) while the readout builds its
    snapshots: they hold no reference cycles, and the collections that their allocations
    trigger scan every tracked object of the process, 7 of the 10.5 us per sample of a
    30 000-sample readout (docs/simulator-notes.md)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


#: Hermite bases in s in [0, 1] (columns: coefficients of s^0 .. s^5) of the end values
#: (rows) q0, q1 - q0, h q0', h q1', h^2 q0'', h^2 q1'': quintic (the six conditions) and
#: cubic (the first four; no accelerations).  The increment q1 - q0 as a row keeps the rates
#: free of the cancellation of two weights on q0 and q1 (joint angles of order 1 rad beside
#: rates of 1e-4 rad/s).
QUINTIC = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],
                    [0.0, 1.0, 0.0, -6.0, 8.0, -3.0], [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],
                    [0.0, 0.0, 0.5, -1.5, 1.5, -0.5], [0.0, 0.0, 0.0, 0.5, -1.0, 0.5]])
CUBIC = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 3.0, -2.0, 0.0, 0.0],
                  [0.0, 1.0, -2.0, 1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 1.0, 0.0, 0.0],
                  [0.0] * 6, [0.0] * 6])
_POWERS = np.arange(6.0)


def hermite(q0, v0, a0, q1, v1, a1, h, s, cubic=None, compiled: bool = False):
    """(q, q') at s in [0, 1] of a step of size h [s]: the quintic Hermite interpolant
    of (q, q', q'') at both ends (q0, v0, a0 and q1, v1, a1, (nq,) each; error
    O(h^6): the readout of energies between steps is as exact as the steps), and
    the cubic one of (q, q') for the components in the boolean mask ``cubic``
    (nq,) (joints under a stiff servo, whose accelerations alternate from step to
    step).  ``s`` a float: returns (q (nq,), q' (nq,)); ``s`` an array (m,) (the
    samples of one step at once): returns (q (m, nq), q' (m, nq)).  ``compiled``:
    the same bases evaluated by :data:`srms_core.sim.fast_step.hermite_kernel` (numba)."""
    s = np.asarray(s, dtype=float)
    n = len(q0)
    mask = np.zeros(n, dtype=bool) if cubic is None else np.asarray(cubic, dtype=bool)
    if compiled:
        ss = np.ascontiguousarray(np.atleast_1d(s))
        q, v = np.empty((len(ss), n)), np.empty((len(ss), n))
        fast_step.hermite_kernel(q0, v0, a0, q1, v1, a1, float(h), ss, mask, QUINTIC, CUBIC, q, v)
    else:
        X = np.stack([q0, q1 - q0, h * v0, h * v1, h * h * a0, h * h * a1])
        S = np.atleast_1d(s)[:, None] ** _POWERS                    # (m, 6): s^k
        dS = np.zeros_like(S)
        dS[:, 1:] = S[:, :-1] * _POWERS[1:]                          # d(s^k)/ds
        q, v = (S @ QUINTIC.T) @ X, (dS @ QUINTIC.T) @ X / h
        if np.any(mask):
            q[:, mask] = ((S @ CUBIC.T) @ X)[:, mask]
            v[:, mask] = ((dS @ CUBIC.T) @ X)[:, mask] / h
    return (q[0], v[0]) if s.ndim == 0 else (q, v)
