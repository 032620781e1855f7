"""command_shaping.CommandShaping without a ROS graph: the core Simulator and the node's values."""
import numpy as np
import pytest

import srms_core
from srms_modal_ros.command_shaping import CommandShaping
from srms_modal_ros.rebuild import default_factory
from srms_modal_ros.sim_support import SIM_PARAMS

VALUES = {p.name: p.default for p in SIM_PARAMS} | {"integration_step": 0.1, "publish_rate": 2.0}
ARM = srms_core.default_model().with_values({"payload.mass": 1000.0, "payload.inertia": 10000.0})


@pytest.fixture(scope="module")
def sim():
    return default_factory(ARM.with_configuration(locked=(True, False, True)), VALUES)


def _residual(sim, on):
    sim.reset()
    sim.set_locked(1, False)
    cs, v = CommandShaping(), VALUES | {"shaping.enabled": on}
    cs.commands(sim, v, "velocity", [(1, 0.01)], 0.1)
    sim.advance(5.0)
    cs.commands(sim, v, "velocity", [(1, 0.0)], 0.1)
    sim.advance(15.0)
    d = []
    for _ in range(40):
        sim.advance(0.5)
        d.append(np.linalg.norm(sim.state().tip_deflection))
    return float(np.sqrt(np.mean(np.square(d)))), cs


def test_shaped_rate_step_leaves_under_five_percent(sim):
    un, cs0 = _residual(sim, False)
    sh, cs = _residual(sim, True)
    assert not cs0.in_force and cs.in_force[1].kind == "zvd"
    assert sh <= 0.05 * un, (un, sh)
    rep = cs.report(VALUES | {"shaping.enabled": True}, ["a", "b", "c"])
    assert rep["shaping_b_kind"] == "zvd" and rep["shaping_b_added_delay_s"] == pytest.approx(cs.in_force[1].added_time)


def test_locked_joint_unshaped_and_design_cached(sim):
    sim.reset()
    sim.set_locked(1, False)
    cs, v = CommandShaping(), VALUES | {"shaping.enabled": True}
    cs.commands(sim, v, "velocity", [(0, 0.0), (1, 0.01)], 0.1)
    assert [j for j, _ in cs.unshaped] == [0] and "locked" in cs.unshaped[0][1]
    d1, _ = cs.design(sim, v, 1, "velocity")
    assert cs.design(sim, v, 1, "velocity")[0] is d1  # cached: same configuration and brakes
    sim.set_locked(0, False)
    assert cs.design(sim, v, 0, "velocity")[0] is not None  # brake released: redesigned
