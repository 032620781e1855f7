"""Stepping of the simulator: ``advance`` and the error-controlled
generalised-alpha method (:mod:`srms_core.sim.integrators`) on the equations of
:mod:`srms_core.sim.equations`.

``step=None``: the step follows a local error estimate held to ``rtol`` in the
modal coordinates of the modes below ``max_frequency`` (each to its own
amplitude, :mod:`srms_core.sim.error_modes`), at most ``max_step``; ``step=h``: fixed
steps.  A step ends on every break of the drives' profiles and lands on a lone
sample time (samples sparser than the step); denser samples come from the
quintic Hermite interpolant of the steps (:func:`srms_core.sim.readout.hermite`, through the
equations' backend, :mod:`srms_core.sim.backend`)
with the accelerations of the kept modes only, on the free base with the
Shuttle velocity that restores the conserved momenta.  With numba, the plain steps
(the same arithmetic) run in :mod:`srms_core.sim.compiled_loop`; this loop takes the
rest (an interval's last step, fresh Jacobians, new error modes, fixed steps).
"""
from __future__ import annotations

import bisect
import math

import numpy as np

from ..model.validation import floats, number
from ..model.yaml_reader import excerpt
from . import energy_ledger
from .equations import AtTime
from .error_modes import AMPLITUDE_FLOOR, ERROR_MODES_MOVE, RESOLVE_FRACTION, RESOLVE_MAX_FACTOR
from .compiled_loop import AVAILABLE as LOOP_AVAILABLE, CompiledLoop
from .integrators import NewtonFailure
from .reference_method import advance_reference
from .state import IntegrationError

__all__ = ["Stepper", "SampleRows"]


class SampleRows:
    """The states at the sample times ``te`` (m,) [s] of one ``advance`` as they come, in
    order: rows t, q, q' of arrays (m,), (m, nq), (m, nq), the first ``n`` filled
    (``append((t, q, q'))``, or the compiled loop writing rows of Q and V in place)."""

    def __init__(self, te, nq: int):
        self.t = np.array(te, dtype=float)
        self.Q = np.empty((len(self.t), nq))
        self.V = np.empty((len(self.t), nq))
        self.n = 0

    def append(self, row) -> None:
        t, q, qd = row
        self.t[self.n], self.Q[self.n], self.V[self.n] = t, q, qd
        self.n += 1

    def __len__(self) -> int:
        return self.n

    def rows(self):
        """(t (n,), Q (n, nq), V (n, nq)) of the filled rows."""
        return self.t[:self.n], self.Q[:self.n], self.V[:self.n]


class Stepper:
    """Time integration of :class:`srms_core.sim.simulator.Simulator`: advances its
    :class:`srms_core.sim.state.SimulatorState` ``st``.

    Parameters
    ----------
    st : SimulatorState
    configs : srms_core.sim.configuration.Configurations
        The error modes of the step control.
    drives : srms_core.reduced.joints.Drives
    integrator : srms_core.sim.integrators.GeneralizedAlpha
    settings : srms_core.sim.settings.SimulatorSettings
        Method, tolerances and cut-off.
    readout : srms_core.sim.readout.Readout
        The states at the samples.
    """

    def __init__(self, st, configs, drives, integrator, settings, readout):
        self.st, self.configs, self.drives, self.integrator = st, configs, drives, integrator
        self.settings, self.readout = settings, readout
        #: the compiled step loop for the plain steps (None: every step in Python)
        self.loop = CompiledLoop(st, drives, integrator, settings, (AMPLITUDE_FLOOR, RESOLVE_FRACTION,
                                                                  RESOLVE_MAX_FACTOR, ERROR_MODES_MOVE)) \
            if LOOP_AVAILABLE else None

    def advance(self, dt: float, sample_times=None, history: bool = False):
        """Integrate ``dt`` seconds with the present inputs.

        Parameters
        ----------
        dt : float >= 0 [s]
        sample_times : array_like, optional
            Increasing times in (t, t + dt] [s] at which to return states.
        history : bool
            Return the states as one :class:`srms_core.sim.state.History` (arrays).

        Returns
        -------
        list[SimState] (or History) at ``sample_times``, or None.
        """
        dt = number("dt", dt, 0.0, unit="s")
        t0, t1 = self.st.time, self.st.time + float(dt)
        te = None
        if sample_times is not None:
            te = floats(sample_times)
            te = None if te is None else np.atleast_1d(te)
            tol_t = 1e-9 * max(1.0, abs(t1))
            if te is None or te.ndim != 1 or np.any(te <= t0 - tol_t) \
                    or np.any(te > t1 + tol_t) or np.any(np.diff(te) < 0):
                raise ValueError(f"sample_times must be increasing times in ({t0:g}, {t1:g}] s, "
                                 f"got {excerpt(sample_times)}")
            te = np.clip(te, t0, t1)
        samples = None if te is None else SampleRows(te, len(self.st.q))
        if dt == 0:
            for t in te if te is not None else ():
                samples.append((t, self.st.q, self.st.v))
        elif self.settings.method == "reference":
            self.st.ledger = None
            advance_reference(self.st, self.drives, self.settings, t1, te, samples)
        else:
            self.advance_alpha(t1, te, samples)
        if samples is None:
            return None
        ts, Q, V = samples.rows()
        if history:
            return self.readout.history(ts, Q, V)
        return self.readout.states(ts, Q, V) if len(ts) else []

    def error_norm(self, e, q, qd):
        """The local error against the tolerance, per mode below the cut-off, in the
        energy norm: a flexible mode's error omega_k |e_k| (kg^0.5 m/s) is held to
        atol + rtol times its own amplitude sqrt(omega_k^2 z_k^2 + z_k'^2) (the square
        root of twice its energy), so every mode that matters keeps its own phase;
        modes whose amplitude is below AMPLITUDE_FLOOR of the largest one (of all
        modes, those above the cut-off included) are left to the integrator's
        dissipation, as the modes above the cut-off are, unless one of those holds at
        least RESOLVE_FRACTION of the largest amplitude and lies below RESOLVE_MAX_FACTOR
        times the cut-off (then it is the motion: held to the same tolerance).
        Rigid-body and mechanism modes: |e_k| against atol + rtol |z_k|."""
        st, cfg = self.st, self.settings
        theta = q[st.model.layout.theta]
        if np.abs(theta - st.modal[3]).max() > ERROR_MODES_MOVE:
            st.modal = self.configs.error_modes(self.st, theta)
            st.eq.set_high_damping(st.modal[4])
        w, B, (nf, nr) = st.modal[:3]
        return st.eq.backend.error_ratio(w, B, nf, nr, q, st.q_ref(), qd, e, cfg.atol, cfg.rtol, AMPLITUDE_FLOOR,
                                         RESOLVE_FRACTION, RESOLVE_MAX_FACTOR * cfg.cutoff)

    def servo_mask(self):
        """Coordinates under a rate or position servo (boolean, (nq,))."""
        mask = np.zeros(self.st.model.nq, dtype=bool)
        th = self.st.model.layout.theta
        for j in range(3):
            mask[th[j]] = not self.st.locked[j] and self.drives.mode[j] in ("velocity", "position")
        return mask

    def advance_alpha(self, t_end, te, samples):
        st, ga = self.st, self.integrator
        eq = st.eq
        breaks, jumps = ([float(b) for b in x] for x in self.drives.breaks())   # lists: bisect per step
        fixed = st.step is not None
        h = st.step if fixed else st.h or self.initial_step()
        k = 0
        servo = self.servo_mask() if te is not None else None   # the drives do not change within a call
        if self.loop is not None and not fixed:       # the compiled loop writes its samples' rows
            kh = np.zeros(1, dtype=np.int64)
            offset = 0 if samples is None else len(samples)   # te[i] is row offset + i
            none = np.empty((0, len(st.q)))
            buffers = (np.zeros(0) if te is None else np.ascontiguousarray(te, dtype=float), kh,
                       none if samples is None else samples.Q[offset:], none if samples is None else samples.V[offset:],
                       np.zeros(len(st.q), dtype=bool) if servo is None else servo)
        while st.time < t_end - 1e-12 * max(1.0, t_end):
            t = st.time
            i = bisect.bisect_right(breaks, t + 1e-12)  # the first break after t
            stop = min(t_end, breaks[i]) if i < len(breaks) else t_end
            ledger = self.ledger(t, stop)
            if self.loop is not None and not fixed:     # the plain steps before stop
                kh[0] = k
                h = self.loop.run(h, stop, buffers, ledger)
                t = st.time
                if samples is not None:                # the rows it wrote
                    samples.n = offset + int(kh[0])
                k = int(kh[0])
            hh = min(h, stop - t)
            if stop - t - hh < 1e-9 * hh:
                hh = stop - t
            t_eval = t + hh
            i = bisect.bisect_left(jumps, t_eval)  # the jumps either side of t_eval
            at_jump = any(abs(t_eval - b) <= 1e-9 * max(1.0, b) for b in jumps[max(i - 1, 0):i + 1])
            t_force = t_eval - 1e-9 * max(1.0, t_eval) if at_jump else t_eval
            sys_t = AtTime(eq, t_force)
            try:
                try:
                    r = ga.step(sys_t, t, st.q, st.v, st.qdd, st.a, hh)
                except NewtonFailure:
                    r = ga.step_damped(sys_t, t, st.q, st.v, st.qdd, st.a, hh)
                    ga.reset_jacobian()
                    st.n_damped += 1
            except NewtonFailure as e:
                # a stiff transient (a saturating servo, a torque step): smaller steps; a fixed
                # step is covered by error-controlled substeps that end on its own end time
                if fixed:
                    st.n_rejected += 1
                    n_before = len(samples) if samples is not None else 0
                    step, st.step, st.h = st.step, None, 0.25 * hh
                    sub = None if te is None else te[k:][te[k:] <= t + hh + 1e-12 * max(1.0, t + hh)]
                    try:
                        self.advance_alpha(t + hh, sub, samples)
                    finally:
                        st.step = step
                    if samples is not None:
                        k += len(samples) - n_before
                    continue
                if hh > 1e-6:
                    h = 0.25 * hh
                    st.n_rejected += 1
                    continue
                raise IntegrationError(str(e)) from None
            if st.step is None:
                err = self.error_norm(ga.error_estimate(hh, st.qdd, r.qdd), r.q, r.qd)
                fac = 0.9 * err ** (-1.0 / 3.0) if err > 0 else 2.0
                if not err <= 1.0:                       # a NaN too
                    if hh <= 1e-9:
                        raise IntegrationError(f"the local error estimate is {err:g} even at a step of "
                                               f"{hh:g} s at t = {t:.6g} s")
                    h = hh * max(0.2, fac) if math.isfinite(fac) else 0.25 * hh
                    st.n_rejected += 1
                    continue
                cand = min(st.max_step, hh * min(2.0, max(0.3, fac)))
                if hh < h:                               # a step clipped at a break or the end
                    h = min(h, cand) if fac < 1.0 else h
                elif not 0.9 <= fac <= 1.25:             # hysteresis: keep h and the Newton matrix
                    h = cand
            q0, v0, a0, alg0 = st.q, st.v, st.qdd, st.a
            lone = None
            if te is not None and k < len(te) and not fixed and t + 1e-9 < te[k] < t_eval - 1e-9 * hh and \
                    (k + 1 >= len(te) or te[k + 1] > t_eval + 1e-12 * max(1.0, t_eval)):
                # a lone sample inside this step (samples sparser than the step): a side step
                # from t to it, the trajectory's steps untouched (clipping a step to land on
                # the sample changes the step size at every sample, each change costing
                # about 1e-9 of the energy: 1.6e-6 over 2000 samples of 1000 s)
                lone = self.side_step(AtTime(eq, te[k]), t, q0, v0, a0, alg0, te[k] - t)
            if ledger is not None:
                r.qd = self.bound_energy(ledger, t, t_eval, st.q, r.q, r.qd)
            st.q, st.v, st.qdd, st.a = r.q, r.qd, r.qdd, r.a
            st.time = t_eval if stop - t_eval > 1e-12 else stop
            st.n_steps += 1
            st.n_rhs += r.iterations
            if te is not None and k < len(te) and te[k] <= st.time + 1e-12:
                k1 = k + int(np.searchsorted(te[k:], st.time + 1e-12, side="right"))
                s = np.clip((te[k:k1] - t) / hh, 0.0, 1.0)      # the samples of this step, at once
                P = st.modal[5]        # accelerations of the kept modes only (error_modes)
                Qs, Vs = eq.backend.hermite(q0, v0, P @ a0, st.q, st.v, P @ st.qdd, hh, s, servo)
                for i in range(k1 - k):
                    if lone is not None and i == 0:
                        samples.append((te[k], lone.q, lone.qd))
                        continue
                    vs = eq.project(Qs[i], Vs[i]) if eq.momentum_rows and 0.0 < s[i] < 1.0 else Vs[i]
                    samples.append((te[k + i], Qs[i], vs))
                k = k1
            if at_jump:
                st.qdd = eq.acceleration(st.time, st.q, st.v)
                st.a = st.qdd.copy()
                ga.reset_jacobian()
        if st.step is None:
            st.h = h
        if st.ledger is not None:                   # the run's figures (Simulator.statistics)
            x, scale = energy_ledger.excess(st.ledger, energy_ledger.energy(st.eq, st.q, st.v), 0.0)
            x, removed = (x / scale, st.ledger[energy_ledger.REMOVED] / scale) if scale > 0.0 else (0.0, 0.0)
            st.energy_excess = x if st.energy_excess is None else max(st.energy_excess, x)
            st.energy_removed = max(st.energy_removed, removed)
        if te is not None:
            while k < len(te):
                samples.append((te[k], st.q.copy(), st.v.copy()))
                k += 1

    def ledger(self, t0: float, t1: float):
        """The energy ledger for the interval (t0, t1) [s] (anchored now if it restarts), or
        None where it does not apply (:func:`srms_core.sim.energy_ledger.guarded`)."""
        st = self.st
        if not energy_ledger.guarded(self.drives, st.eq.unlocked, t0, t1):
            st.ledger = None
        elif st.ledger is None:
            st.ledger = energy_ledger.new_ledger(energy_ledger.energy(st.eq, st.q, st.v))
        return st.ledger

    def bound_energy(self, ledger, t0, t1, q0, q1, v1):
        """The end rates of an accepted step from t0 (q0) to t1 [s] (q1, v1) with the energy
        the step created above the ledger's bound removed (:func:`energy_ledger.project`),
        and the step in the ledger; :func:`energy_ledger.energy_step_kernel` likewise in the
        compiled loop."""
        eq = self.st.eq
        M = eq.m.mass_matrix(q1)
        dW = energy_ledger.step_work(self.drives, eq.unlocked, eq.th, 0.5 * (t0 + t1), q0, q1)
        E1 = energy_ledger.energy(eq, q1, v1, M)
        x, scale = energy_ledger.excess(ledger, E1, dW)
        removed = 0.0
        if x > energy_ledger.SLACK * scale:
            v1, removed = energy_ledger.project(eq, q1, v1, M, x)
        energy_ledger.record(ledger, E1 - removed, dW, removed)
        return v1

    def side_step(self, system, t, q, v, qdd, a, h):
        """One step of ``h`` from the step start (t, q, v, qdd, a), the integrator's stored
        Newton matrix and convergence rate kept for the trajectory's own steps; None if
        Newton fails (the sample is then interpolated)."""
        ga = self.integrator
        kept = ga.chord()
        try:
            return ga.step(system, t, q, v, qdd, a, h)
        except NewtonFailure:
            return None
        finally:
            ga.restore_chord(kept)

    def initial_step(self):
        w, _, (nf, _) = self.st.modal[:3]
        return min(self.st.max_step, 0.02 / float(np.max(w[:nf]))) if nf else self.st.max_step
