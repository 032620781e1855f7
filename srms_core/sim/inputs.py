"""Inputs of the simulator: brakes, drive commands and setpoint profiles, the
integration step, and states set from outside (elastic coordinates, a mode of
the linearised model, the static deflection under a load).

Brakes switch the configuration (:mod:`srms_core.reduced.joints`: with the Craig-Bampton
basis the state carries over exactly); commands are checked against the drive
limits before any is applied; a setpoint that jumps restarts the acceleration
history of the integrator, a ramp (first-order hold) does not.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..model.validation import floats, integer, number
from ..model.yaml_reader import excerpt
from ..reduced.joints import check_joint
from ..reduced.profiles import Constant, Profile, Ramp
from .participation import input_spectrum
from .statics import static_deflection

__all__ = ["Inputs"]


class Inputs:
    """Brakes, drives, step and set states of :class:`srms_core.sim.simulator.Simulator`:
    they change the simulator's :class:`srms_core.sim.state.SimulatorState` ``st`` through
    its :class:`srms_core.sim.configuration.Configurations` ``configs``.

    Parameters
    ----------
    st : SimulatorState
    configs : Configurations
    drives : srms_core.reduced.joints.Drives
    """

    def __init__(self, st, configs, drives):
        self.st, self.configs, self.drives = st, configs, drives

    def set_locked(self, j, locked) -> None:
        """Apply (``locked=True``) or release joint ``j``'s brake (j in 0..2).

        Applying holds the current joint angle.  With the Craig-Bampton basis the
        state carries over exactly; with the 'modes' basis the elastic state is
        projected onto the new mode set (:func:`srms_core.reduced.joints.carry_over`)."""
        j = check_joint(j)
        if not isinstance(locked, (bool, np.bool_)):
            raise ValueError(f"locked must be a boolean (True = brake on), got {locked!r}")
        new = list(self.st.locked)
        new[j] = bool(locked)
        if tuple(new) == self.st.locked:
            return
        if locked:
            self.st.held[j] = self.st.q[self.st.model.layout.theta[j]]
        self.configs.switch(self.st, tuple(new))

    def set_command(self, j, mode: str, value: float = 0.0, ramp: float = 0.0) -> None:
        """Drive command of joint ``j`` (0..2): ``mode`` 'effort' [N m], 'velocity'
        [rad/s], 'position' [rad] or 'none'. ValueError beyond the limits of
        :class:`srms_core.reduced.joints.DriveParams`. ``ramp`` [s] > 0 with an unchanged
        mode: the setpoint moves linearly from its present value to ``value`` over
        ``ramp`` seconds (first-order hold; no restart of the integrator)."""
        self.set_commands([(j, mode, value)], ramp)

    def set_commands(self, commands, ramp: float = 0.0) -> None:
        """Several commands [(j, mode, value)] at once, all or nothing (every one is
        checked before any is applied); see :meth:`set_command`."""
        checked = [self.drives.check(j, mode, value) for j, mode, value in commands]
        ramp = number("ramp", ramp, 0.0, unit="s")
        self.st.before = self.input_snapshot()
        changed = mode_changed = jump = False
        for j, mode, value in checked:
            same = self.drives.mode[j] == mode
            prof = self.drives.profile[j]
            if same and prof(math.inf) == value and (mode == "none" or prof(self.st.time) == value
                                                     or isinstance(prof, Ramp)):
                continue                                  # unchanged target: the integrator goes on
            changed = True
            if same and ramp > 0 and mode != "none":
                self.drives.profile[j] = Ramp(prof(self.st.time), value, self.st.time, self.st.time + ramp)
            else:
                mode_changed |= not same
                jump = True
                self.drives.mode[j] = mode
                self.drives.profile[j] = Constant(value)
        if changed:
            self.inputs_changed(mode_changed, jump)

    def set_profiles(self, profiles) -> None:
        """Several time-varying setpoints [(j, mode, profile)] at once, all or nothing:
        every profile is checked against the limits of its mode before any is applied,
        then the integrator is told once (see :meth:`set_profile`)."""
        checked = []
        entries = list(profiles) if isinstance(profiles, (list, tuple)) else None
        if entries is None or not all(isinstance(e, (list, tuple)) and len(e) == 3 for e in entries):
            raise ValueError(f"profiles must be a list of (joint, mode, profile) triples, got {excerpt(profiles)}")
        for j, mode, profile in entries:
            if not isinstance(profile, Profile):
                raise ValueError(f"profile must be an srms_core.reduced.profiles.Profile, got {type(profile).__name__}")
            j, mode, _ = self.drives.check(j, mode, 0.0)
            self.drives.check(j, mode, profile.extreme())
            checked.append((j, mode, profile))
        mode_changed = False
        self.st.before = self.input_snapshot()
        for j, mode, profile in checked:
            mode_changed |= self.drives.mode[j] != mode
            self.drives.mode[j], self.drives.profile[j] = mode, profile
        if checked:
            self.inputs_changed(mode_changed)

    def drive_torques(self) -> np.ndarray:
        """Torques (3,) [N m] the drives apply now (zero on locked joints and 'none')."""
        th = self.st.model.layout.theta
        return self.drives.torque(self.st.time, self.st.q[th], self.st.v[th], self.st.eq.unlocked)

    def set_step(self, step=None, max_step=None) -> None:
        """Fixed step [s] of the generalised-alpha method (None: adaptive) and the
        largest adaptive step [s]; takes effect at the next step."""
        self.st.step = None if step is None else number("step", step, 0.0, 10.0, low_open=True, unit="s")
        if max_step is not None:
            self.st.max_step = number("max_step", max_step, 0.0, 10.0, low_open=True, unit="s")
        self.st.h = None

    def set_profile(self, j, mode: str, profile: Profile) -> None:
        """A time-varying setpoint (:mod:`srms_core.reduced.profiles`) for joint ``j``."""
        old = self.drives.mode[check_joint(j)]
        self.st.before = self.input_snapshot()
        self.drives.set_profile(j, mode, profile)
        self.inputs_changed(old != mode)

    def inputs_changed(self, mode_changed: bool, jump: bool = True) -> None:
        """After new commands: a drive mode change may change the mode set ('modes'
        basis) and always the Jacobian; a jump of a setpoint restarts the
        acceleration history; a ramp (continuous) needs neither; a drive's new time content
        (:meth:`note_inputs`) may change the resolved modes (a restart)."""
        spectra = self.note_inputs()
        if mode_changed and self.configs.settings.basis == "modes":
            self.configs.switch(self.st, self.st.locked)
            return
        self.st.eq.drives = self.drives
        self.st.solver = None
        if mode_changed or spectra:
            self.configs.restart(self.st)
        elif jump:
            self.st.qdd = self.st.eq.acceleration(self.st.time, self.st.q, self.st.v)
            self.st.a = self.st.qdd.copy()

    def input_snapshot(self):
        """The drives before a change of commands (:meth:`note_inputs`)."""
        return list(self.drives.mode), list(self.drives.profile), self.drive_torques()

    def note_inputs(self) -> bool:
        """After new commands or profiles (their snapshot before in ``st.before``): each
        changed drive's vibration spectrum (:func:`srms_core.sim.participation.input_spectrum`,
        the profile from now on, the servo about the joint's inertia at the present state)
        raises that joint's running weight in ``st.spectra`` (the largest over the run: a mode
        a past input excited keeps vibrating).  True if a weight rose (the mode set is chosen
        anew)."""
        st = self.st
        if st.before is None:
            return False
        modes0, profiles0, tau0 = st.before
        st.before = None
        m = st.model
        M = None
        rose = False
        for j in range(3):
            mode, prof = self.drives.mode[j], self.drives.profile[j]
            if mode == "none" or (mode == modes0[j] and prof is profiles0[j]):
                continue
            tj = m.layout.theta[j]
            if M is None:
                M = m.mass_matrix(st.q)
            rigid = list(range(m.layout.nb)) + [tj]             # the joint's inertia with the arm rigid
            J = 1.0 / np.linalg.inv(M[np.ix_(rigid, rigid)])[-1, -1]
            W = input_spectrum(prof, mode, st.time, float(tau0[j]), J, self.drives.params, j,
                               float(st.q[tj]), float(st.v[tj]))
            old = st.spectra.get(j)
            if old is None or np.any(W > old):
                st.spectra[j] = W if old is None else np.maximum(old, W)
                rose = True
        if rose:
            st.spectra_version += 1
        return rose

    def set_modal(self, values, rates=None) -> None:
        """Set the elastic coordinates (k,) (and rates (k,), default unchanged), link 1 first."""
        m = self.st.model
        k = m.n_modal
        idx = np.concatenate([m.layout.eta1, m.layout.eta2])
        for name, v in (("modal values", values), ("modal rates", rates)):
            if v is None:
                continue
            if floats(v, (k,)) is None:
                raise ValueError(f"{name} must be {k} finite numbers ({', '.join(m.basis.labels)}), "
                                 f"got {excerpt(v)}")
        q, qd = self.st.q.copy(), self.st.v.copy()
        q[idx] = floats(values, (k,))
        if rates is not None:
            qd[idx] = floats(rates, (k,))
        self.configs.install(self.st, self.st.key, q, qd)

    def excite_mode(self, amplitude: float, mode: int = 0) -> None:
        """Displace the arm (at rest) along flexible mode ``mode`` (0-based) of the
        linearised model (Eq. 28) at the current joint angles; ``amplitude`` is the
        coordinate of the mass-normalised eigenvector [kg^0.5 m], signed as the exact
        modes are (a positive amplitude moves the payload centre along +n3)."""
        amplitude = number("amplitude", amplitude, unit="kg^0.5 m")
        m = self.st.model
        K, M = m.linearise(self.st.q[m.layout.theta])
        lam, V = scipy.linalg.eigh(K, M)
        k = m.n_near_zero()
        mode = integer("mode", mode, 0, len(lam) - k - 1)
        v = V[:, k + mode]
        # the exact modes' sign convention (srms_core.modes.shapes): the payload centre moves along
        # +n3, the normal of the end effector
        a3 = float(m.g3 @ self.st.q)
        if np.array([-math.sin(a3), math.cos(a3)]) @ (m.point_jacobian(self.st.q, "G") @ v) < 0.0:
            v = -v
        self.configs.install(self.st, self.st.key, self.st.q + amplitude * v, np.zeros(m.nq))

    def set_static_load(self, force) -> None:
        """Start from rest in the static deflection under a force (2,) [N] at the
        payload centre G, given in the Shuttle frame (x along the Shuttle axis).

        The Shuttle is held while the load acts (on the free base the deflection is
        the one relative to the Shuttle); every joint must be locked or held by a
        position servo (an unlocked joint has no static equilibrium)."""
        f = floats(force, (2,))
        if f is None:
            raise ValueError(f"static load must be 2 finite numbers (FX, FY) [N], got {excerpt(force)}")
        free = [j + 1 for j in range(3) if not self.st.locked[j] and self.drives.mode[j] != "position"]
        if free:
            raise ValueError(f"static load: joint(s) {free} are released without a position servo; "
                             f"lock them first (no static equilibrium)")
        m, eq = self.st.model, self.st.eq
        q = static_deflection(m, self.st.q, eq.q_held, self.drives, self.st.time, eq.unlocked, f)
        self.st.static_load = tuple(float(v) for v in f)     # an input of the mode resolution
        self.configs.install(self.st, self.st.key, q, np.zeros(m.nq))
