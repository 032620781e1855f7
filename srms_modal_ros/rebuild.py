"""The simulator node's model (no rclpy): the core Simulator for the node's parameters,
the key that says when ``~/reset`` must rebuild it, and the rebuild on a worker thread."""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

__all__ = ["REBUILD", "integrator_steps", "default_factory", "build_key", "Rebuilder"]

#: besides the arm parameters (but brakes act at once), these take effect at ~/reset
REBUILD = ("damping_ratio", "high_mode_damping", "basis", "max_frequency", "modes_per_link", "foreshortening",
           "integrator.method", "integrator.reference_solver", "integrator.step", "integrator.adaptive",
           "integrator.max_step", "integrator.rho_inf", "integrator.rtol", "integrator.atol",
           "servo.position_kp", "servo.position_kd", "servo.rate_gain")
SERVO = ("position_kp", "position_kd", "rate_gain")  # DriveParams fields set by servo.<field>


def drive_params(values):
    """srms_core DriveParams: the core's defaults (limits) with the node's servo.* gains."""
    from srms_core.reduced.joints import DriveParams
    return DriveParams(**{f: list(values[f"servo.{f}"]) for f in SERVO if f"servo.{f}" in values})


def integrator_steps(values):
    """(fixed step or None, largest step) [s] of the core simulator for the node's parameters."""
    if values["integrator.adaptive"]:
        return None, values["integrator.max_step"]
    step = values["integrator.step"] or values["integration_step"]
    return step, step


def default_factory(arm, values):
    """srms_core.sim.simulator.Simulator of ``arm`` with the node's parameters ``values``."""
    from srms_core.sim.simulator import Simulator
    step, max_step = integrator_steps(values)
    return Simulator(arm, basis=values["basis"], max_frequency=values["max_frequency"] or None,  # 0: automatic
                     modes_per_link=values["modes_per_link"], foreshortening=values["foreshortening"],
                     damping_ratio=values["damping_ratio"], high_mode_damping=values["high_mode_damping"],
                     method=values["integrator.method"],
                     reference_solver=values["integrator.reference_solver"], step=step, max_step=max_step,
                     rho_inf=values["integrator.rho_inf"], rtol=values["integrator.rtol"],
                     atol=values["integrator.atol"], drive_params=drive_params(values))


def build_key(arm, values) -> tuple:
    """What the built model depends on: every arm value but the brakes (they act at once)
    and the :data:`REBUILD` parameters."""
    return (tuple(v for k, v in arm.values.items() if k != "configuration.locked"),
            tuple(tuple(values[k]) if isinstance(values[k], list) else values[k] for k in REBUILD))


class Rebuilder:
    """One rebuild at a time of ``factory(arm, values)`` on a worker thread."""

    def __init__(self, factory):
        self._factory = factory
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="srms_sim_rebuild")
        self._future = None
        self.key = self.arm = None  # of the rebuild in progress

    @property
    def pending(self) -> bool:
        """A rebuild was started and not taken yet."""
        return self._future is not None

    def start(self, key, arm, values) -> None:
        self.key, self.arm = key, arm
        self._future = self._worker.submit(self._factory, arm, dict(values))

    def done(self) -> bool:
        return self._future is not None and self._future.done()

    def take(self):
        """(simulator, None), or (None, the reason) if the factory raised; no longer pending.
        Call when :meth:`done`."""
        fut, self._future = self._future, None
        try:
            return fut.result(), None
        except Exception as e:  # noqa: BLE001 -- any failure of the core: kept as the reason
            return None, f"rebuild failed, previous model kept: {type(e).__name__}: {e}"

    def shutdown(self) -> None:
        self._worker.shutdown(wait=False, cancel_futures=True)
