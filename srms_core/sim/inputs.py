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
from .statics import static_deflection

__all__ = ["InputsMixin"]


class InputsMixin:
    """Brakes, drives, step and set states of :class:`srms_core.sim.simulator.Simulator`."""

    def set_locked(self, j, locked) -> None:
        """Apply (``locked=True``) or release joint ``j``'s brake (j in 0..2).

        Applying holds the current joint angle.  With the Craig-Bampton basis the
        state carries over exactly; with the 'modes' basis the elastic state is
        projected onto the new mode set (:func:`srms_core.reduced.joints.carry_over`)."""
        j = check_joint(j)
        if not isinstance(locked, (bool, np.bool_)):
            raise ValueError(f"locked must be a boolean (True = brake on), got {locked!r}")
        new = list(self._locked)
        new[j] = bool(locked)
        if tuple(new) == self._locked:
            return
        if locked:
            self._held[j] = self._q[self._model.layout.theta[j]]
        self._switch(tuple(new))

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
        self._before = self._input_snapshot()
        changed = mode_changed = jump = False
        for j, mode, value in checked:
            same = self.drives.mode[j] == mode
            prof = self.drives.profile[j]
            if same and prof(math.inf) == value and (mode == "none" or prof(self.time) == value
                                                     or isinstance(prof, Ramp)):
                continue                                  # unchanged target: the integrator goes on
            changed = True
            if same and ramp > 0 and mode != "none":
                self.drives.profile[j] = Ramp(prof(self.time), value, self.time, self.time + ramp)
            else:
                mode_changed |= not same
                jump = True
                self.drives.mode[j] = mode
                self.drives.profile[j] = Constant(value)
        if changed:
            self._inputs_changed(mode_changed, jump)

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
        self._before = self._input_snapshot()
        for j, mode, profile in checked:
            mode_changed |= self.drives.mode[j] != mode
            self.drives.mode[j], self.drives.profile[j] = mode, profile
        if checked:
            self._inputs_changed(mode_changed)

    @property
    def drive_modes(self) -> tuple:
        """Drive mode of each joint (3 str: 'effort', 'velocity', 'position' or 'none');
        a locked joint keeps its mode, idle until the release."""
        return tuple(self.drives.mode)

    @property
    def drive_setpoints(self) -> np.ndarray:
        """Commanded targets (3,) [N m, rad/s or rad by mode]: a profile's value at its
        last definition time (a ramp's end value)."""
        return self.drives.value

    def drive_torques(self) -> np.ndarray:
        """Torques (3,) [N m] the drives apply now (zero on locked joints and 'none')."""
        th = self._model.layout.theta
        return self.drives.torque(self.time, self._q[th], self._v[th], self._eq.unlocked)

    def check_command(self, j, mode: str, value: float = 0.0) -> None:
        """ValueError unless the command is within the drive limits (nothing applied)."""
        self.drives.check(j, mode, value)

    def set_step(self, step=None, max_step=None) -> None:
        """Fixed step [s] of the generalised-alpha method (None: adaptive) and the
        largest adaptive step [s]; takes effect at the next step."""
        self.step = None if step is None else number("step", step, 0.0, 10.0, low_open=True, unit="s")
        if max_step is not None:
            self.max_step = number("max_step", max_step, 0.0, 10.0, low_open=True, unit="s")
        self._h = None

    def set_profile(self, j, mode: str, profile: Profile) -> None:
        """A time-varying setpoint (:mod:`srms_core.reduced.profiles`) for joint ``j``."""
        old = self.drives.mode[check_joint(j)]
        self._before = self._input_snapshot()
        self.drives.set_profile(j, mode, profile)
        self._inputs_changed(old != mode)

    def _inputs_changed(self, mode_changed: bool, jump: bool = True) -> None:
        """After new commands: a drive mode change may change the mode set ('modes'
        basis) and always the Jacobian; a jump of a setpoint restarts the
        acceleration history; a ramp (continuous) needs neither."""
        spectra = self._note_inputs()                    # the inputs' time content: the mode set anew
        if mode_changed and self.basis_kind == "modes":
            self._switch(self._locked)
            return
        self._eq.drives = self.drives
        self._solver = None
        if mode_changed or spectra:
            self._restart()
        elif jump:
            self._qdd = self._eq.acceleration(self.time, self._q, self._v)
            self._a = self._qdd.copy()

    def set_modal(self, values, rates=None) -> None:
        """Set the elastic coordinates (k,) (and rates (k,), default unchanged), link 1 first."""
        m = self._model
        k = m.n_modal
        idx = np.concatenate([m.layout.eta1, m.layout.eta2])
        for name, v in (("modal values", values), ("modal rates", rates)):
            if v is None:
                continue
            if floats(v, (k,)) is None:
                raise ValueError(f"{name} must be {k} finite numbers ({', '.join(m.basis.labels)}), "
                                 f"got {excerpt(v)}")
        q, qd = self._q.copy(), self._v.copy()
        q[idx] = floats(values, (k,))
        if rates is not None:
            qd[idx] = floats(rates, (k,))
        self._install(self._key, q, qd)

    def excite_mode(self, amplitude: float, mode: int = 0) -> None:
        """Displace the arm (at rest) along flexible mode ``mode`` (0-based) of the
        linearised model (Eq. 28) at the current joint angles; ``amplitude`` is the
        coordinate of the mass-normalised eigenvector [kg^0.5 m], signed as the exact
        modes are (a positive amplitude moves the payload centre along +n3)."""
        amplitude = number("amplitude", amplitude, unit="kg^0.5 m")
        m = self._model
        K, M = m.linearise(self._q[m.layout.theta])
        lam, V = scipy.linalg.eigh(K, M)
        k = m.n_near_zero()
        mode = integer("mode", mode, 0, len(lam) - k - 1)
        v = V[:, k + mode]
        # the exact modes' sign convention (srms_core.modes.shapes): the payload centre moves along
        # +n3, the normal of the end effector
        a3 = float(m.g3 @ self._q)
        if np.array([-math.sin(a3), math.cos(a3)]) @ (m.point_jacobian(self._q, "G") @ v) < 0.0:
            v = -v
        self._install(self._key, self._q + amplitude * v, np.zeros(m.nq))

    def set_static_load(self, force) -> None:
        """Start from rest in the static deflection under a force (2,) [N] at the
        payload centre G, given in the Shuttle frame (x along the Shuttle axis).

        The Shuttle is held while the load acts (on the free base the deflection is
        the one relative to the Shuttle); every joint must be locked or held by a
        position servo (an unlocked joint has no static equilibrium)."""
        f = floats(force, (2,))
        if f is None:
            raise ValueError(f"static load must be 2 finite numbers (FX, FY) [N], got {excerpt(force)}")
        free = [j + 1 for j in range(3) if not self._locked[j] and self.drives.mode[j] != "position"]
        if free:
            raise ValueError(f"static load: joint(s) {free} are released without a position servo; "
                             f"lock them first (no static equilibrium)")
        m, eq = self._model, self._eq
        q = static_deflection(m, self._q, eq.q_held, self.drives, self.time, eq.unlocked, f)
        self._static_load = tuple(float(v) for v in f)     # an input of the mode resolution
        self._install(self._key, q, np.zeros(m.nq))
