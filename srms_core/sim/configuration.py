"""The simulator's brake configurations: the shape basis and reduced model of each (brakes,
mode-set brakes) key, cached, the modes of the step control at the present joint angles, and
the operations that make a configuration current in a
:class:`srms_core.sim.state.SimulatorState` (install, switch, restart, reset).
"""
from __future__ import annotations

import numpy as np

from ..modes.craig_bampton import craig_bampton_basis
from ..modes.ritz_basis import mode_basis
from ..reduced.joints import carry_over, gear_coupling, modal_damping_matrix
from ..reduced.tangent_model import ReducedModel
from .equations import Equations
from .error_modes import ERROR_MODES_MOVE, linearised_modes
from .participation import basis_limit, input_forces, resolver

__all__ = ["Configurations"]

#: cached error-mode sets kept at most (long slews revisit few angles)
ERROR_MODE_CACHE = 4096


class Configurations:
    """Models, damping and error modes of the configurations of one simulator.

    Parameters
    ----------
    arm : ArmModel
    settings : SimulatorSettings
    modes_at_deg : 3 floats [deg]
        Joint angles of the mode sets and of the linearisation of the modal damping.
    drives : srms_core.reduced.joints.Drives
    integrator : srms_core.sim.integrators.GeneralizedAlpha
        Told to forget its Jacobian when the equations change.
    """

    def __init__(self, arm, settings, modes_at_deg, drives, integrator):
        self.arm, self.settings, self.modes_at_deg = arm, settings, modes_at_deg
        self.drives, self.integrator = drives, integrator
        self.cache: dict = {}
        self.bases: dict = {}

    def mode_set_locked(self, locked) -> tuple:
        s = self.settings
        if s.basis != "modes" or s.mode_set == "brakes":
            return tuple(locked) if s.basis == "modes" else ()
        return tuple(bool(b) or self.drives.mode[j] in ("velocity", "position") for j, b in enumerate(locked))

    def basis(self, ms_locked):
        if ms_locked not in self.bases:
            s = self.settings
            if s.basis == "craig-bampton":
                b = craig_bampton_basis(self.arm, s.cutoff)
            else:
                src = "clamped-free" if s.basis == "clamped-free" else s.source
                ms_arm = self.arm.with_configuration(locked=ms_locked or self.arm.locked,
                                                     theta_deg=self.modes_at_deg)
                b = mode_basis(ms_arm, s.modes_per_link, src, s.tol)
            self.bases[ms_locked] = b
        return self.bases[ms_locked]

    def config(self, key):
        """(ReducedModel, damping matrix or None) of a key (brakes, mode-set brakes), cached."""
        if key not in self.cache:
            locked, ms_locked = key
            model = ReducedModel(self.arm.with_configuration(locked=locked), self.basis(ms_locked),
                                 foreshortening=self.settings.foreshortening)
            theta = np.radians(self.modes_at_deg)
            C = modal_damping_matrix(model, self.settings.damping_ratio, theta)
            self.cache[key] = (model, C)
        return self.cache[key]

    def error_modes(self, st, theta=None):
        """(omega (f,), B (k, nq), (nf, nr), theta, C_high, P_kept): the modes of the step
        control at the joint angles ``theta`` [rad] (default the present ones of the state
        ``st``; :func:`srms_core.sim.error_modes.linearised_modes`), joints under a rate or
        position servo held by their brake stiffness.  Cached per configuration,
        servo state and angles rounded to ERROR_MODES_MOVE; recomputed when the
        joints have moved by ERROR_MODES_MOVE since (a mode set of other angles would
        let the modes above the cut-off leak into the error of those below), and per the
        run's inputs: above the cut-off, the modes the active drives (their spectra, ``st.spectra``)
        and a static load excite are resolved too (:mod:`srms_core.sim.participation`; up to
        the basis's limit, or none above a user's max_frequency cap: those are entered in
        ``st.unresolved``)."""
        if theta is None:
            theta = st.q[st.model.layout.theta]
        theta = np.round(np.asarray(theta, dtype=float) / ERROR_MODES_MOVE) * ERROR_MODES_MOVE
        servo = tuple(not st.locked[j] and self.drives.mode[j] in ("velocity", "position") for j in range(3))
        # the drives acting (a brake application is not an input: the brake absorbs the arrested
        # rotor's energy, and the modes of the braked joint's spring above the cut-off stay
        # quasi-static and damped, high_mode_damping; resolved, their undamped vibration costs
        # 40 x the steps and integrates to a spurious energy rise, test_simulate's brake slew)
        inputs = tuple(j for j in range(3) if not st.locked[j] and self.drives.mode[j] != "none")
        key = ("error", st.key, servo, tuple(theta), inputs, st.static_load, st.spectra_version)
        if key not in self.cache:
            s = self.settings
            lk = np.asarray(self.arm.values["joints.locked_stiffness"], float)
            limit = basis_limit(self.arm) if s.mode_resolution == "auto" else s.cutoff
            weights = [st.spectra.get(j) for j in inputs] + [None]      # None: 1 (a step; the static load)
            resolve = resolver(st.model, theta, input_forces(st.model, theta, inputs, st.static_load),
                               s.cutoff, max(limit, s.cutoff), st.unresolved, weights)
            w, B, counts, C_high, P_kept = linearised_modes(st.model, theta, servo, lk, s.cutoff,
                                                            s.high_mode_damping, resolve)
            if len(self.cache) > ERROR_MODE_CACHE:
                self.cache = {k: v for k, v in self.cache.items() if k[0] != "error"}
            self.cache[key] = (w, B, counts, theta, C_high, P_kept)
        return self.cache[key]

    def install(self, st, key, q, qd, keep_ledger: bool = False):
        """Make configuration ``key`` current in the state ``st`` with (q, q'); the energy
        ledger restarts (a state set from outside) unless ``keep_ledger`` (a brake switch,
        which only removes energy: :mod:`srms_core.sim.energy_ledger`)."""
        if not keep_ledger:
            st.ledger = None
        st.key = key
        st.locked = key[0]
        st.model, st.C = self.config(key)
        m = st.model
        st.q = np.array(q, dtype=float)
        st.v = np.array(qd, dtype=float)
        p0 = None
        if m.free:
            M = m.mass_matrix(st.q)
            p = M @ st.v
            p0 = np.array([p[0], p[1], p[2] + st.q[0] * p[1] - st.q[1] * p[0]])
        st.eq = Equations(m, st.held, self.drives, st.C, st.locked, p0)
        self.restart(st)

    def restart(self, st):
        """Consistent accelerations at the current state (after any change of the
        equations: the generalised-alpha history starts afresh)."""
        st.modal = self.error_modes(st)
        st.eq.set_high_damping(st.modal[4])
        st.qdd = st.eq.acceleration(st.time, st.q, st.v)
        st.a = st.qdd.copy()
        self.integrator.reset_jacobian()
        st.solver = None

    def switch(self, st, locked: tuple) -> None:
        """Brakes ``locked`` (3 bool) in the state ``st``: the same configuration gets new
        equations (held angles, drives), another one the carried-over state."""
        key = (tuple(locked), self.mode_set_locked(locked))
        if key == st.key:
            st.eq = Equations(st.model, st.held, self.drives, st.C, st.locked, st.eq.p0)
            self.restart(st)
            return
        old = st.model
        q, qd = st.q, st.v
        new = self.config(key)[0]
        if new.basis is not old.basis:
            q, qd = carry_over(old, new, q, qd)
        # a released gear train joins at rest: momentum kept, no energy created
        qd = gear_coupling(new, q, qd, [a and not b for a, b in zip(st.locked, locked)])
        self.install(st, key, q, qd, keep_ledger=True)

    def reset(self, st) -> None:
        """The state ``st`` back to t = 0: the arm's brakes and joint angles, at rest,
        undeformed, drives off ('none')."""
        for j in range(3):
            self.drives.set_command(j, "none")
        st.time = 0.0
        st.static_load, st.spectra, st.before = None, {}, None
        st.spectra_version = 0
        st.energy_excess, st.energy_removed = None, 0.0
        st.unresolved.clear()                                  # recorded when error modes are computed:
        self.cache = {k: v for k, v in self.cache.items() if k[0] != "error"}
        locked = tuple(bool(b) for b in self.arm.locked)
        key = (locked, self.mode_set_locked(locked))
        model = self.config(key)[0]
        st.held = np.array(self.arm.theta, dtype=float)
        self.install(st, key, model.q_reference(self.arm.theta), np.zeros(model.nq))
