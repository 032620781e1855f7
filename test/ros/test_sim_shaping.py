"""Input shaping on the simulator node (shaping.* parameters; issue 20 item 3), in-process with
the node's executor and ~/step (deterministic: no wall-time dependence)."""
import numpy as np
import pytest
from sensor_msgs.msg import JointState

from .ros_helpers import spin_until, trigger
from .test_sim_node import JOINTS, LIGHT, Rig, _ns

STEP = ["publish_rate:=2.0", "integration_step:=0.1"]  # ~/step = 0.5 s
RATE, T_OFF, T_END, WINDOW_FROM = 0.01, 5.0, 40.0, 20.0  # rad/s elbow rate step on for 5 s; residual over 20-40 s


@pytest.fixture
def rig(context, executor, client_node):
    r = Rig(context, executor, client_node, extra=LIGHT + STEP + ["configuration.locked:=[true,false,true]"])
    yield r
    executor.remove_node(r.node)
    r.node.destroy_node()


def _rate(rig, value):
    rig.deliver(lambda: rig.cmd.publish(JointState(name=[JOINTS[1]], velocity=[value])))


def _slew_residual(rig):
    """RMS of |tip_deflection| over [WINDOW_FROM, T_END] s after an elbow rate step on for T_OFF s."""
    rig.tips.clear()
    _rate(rig, RATE)
    rig.run(int(T_OFF / 0.5))
    _rate(rig, 0.0)
    rig.run(int((T_END - T_OFF) / 0.5))
    d = [(_ns(m.header.stamp) * 1e-9, np.linalg.norm([m.vector.x, m.vector.y, m.vector.z])) for m in rig.tips]
    sel = [x for t, x in d if t >= WINDOW_FROM - 1e-9]
    assert len(sel) >= int((T_END - WINDOW_FROM) / 0.5)
    return float(np.sqrt(np.mean(np.square(sel))))


def test_shaping_leaves_at_most_five_percent_of_the_residual_and_reports_the_shaper(rig):
    unshaped = _slew_residual(rig)
    assert trigger(rig.ex, rig.reset_cli).success
    assert rig.set("shaping.enabled", True).successful
    shaped = _slew_residual(rig)
    print(f"\nSHAPING elbow rate step {RATE} rad/s for {T_OFF} s (zvd): residual {unshaped:.3e} -> {shaped:.3e} m "
          f"ratio {shaped / unshaped:.2e}")
    assert unshaped > 1e-4 and shaped <= 0.05 * unshaped
    d = rig.node.shaping.in_force[1]
    rig.diags.clear()
    rig.node._publish_diagnostics()
    spin_until(rig.ex, lambda: rig.diags, what="/diagnostics")
    kv = {k.key: k.value for k in rig.diags[-1].status[0].values}
    assert kv["shaping_enabled"] == "True" and kv["shaping_shaper"] == "zvd"
    assert kv[f"shaping_{JOINTS[1]}_kind"] == "zvd"
    assert float(kv[f"shaping_{JOINTS[1]}_modes_rad_s"].split(",")[0]) == pytest.approx(d.modes[0]["omega_rad_s"],
                                                                                       rel=1e-5)
    assert float(kv[f"shaping_{JOINTS[1]}_added_delay_s"]) == pytest.approx(d.added_time, rel=1e-5)


def test_bad_shaping_parameters_rejected_previous_shaper_kept(rig):
    assert rig.set("shaping.enabled", True).successful
    _rate(rig, RATE)
    before = rig.node.shaping.in_force[1]
    for name, value in (("shaping.shaper", "zz"), ("shaping.vibration_tolerance", 1.0),
                        ("shaping.vibration_tolerance", 0.0), ("shaping.modes", 0), ("shaping.modes", 11)):
        res = rig.set(name, value)
        assert not res.successful and name in res.reason, (name, value, res.reason)
    assert not rig.set("shaping.enabled", 1).successful  # wrong type: rclpy's own rejection
    assert rig.node.guard.values["shaping.shaper"] == "zvd"
    assert rig.node.guard.values["shaping.vibration_tolerance"] == 0.05
    rig.run(1)
    _rate(rig, 0.0)
    after = rig.node.shaping.in_force[1]
    np.testing.assert_allclose(after.shaper.times, before.shaper.times)
    assert after.kind == "zvd"


def test_locked_joint_passes_unshaped_warned_and_counted(rig):
    assert rig.set("shaping.enabled", True).successful
    rig.deliver(lambda: rig.cmd.publish(JointState(name=[JOINTS[0]], velocity=[0.0])))
    assert rig.node.diag.stats["shaping_unshaped"] == 1 and 0 not in rig.node.shaping.in_force
    rig.run(1)  # no crash: the node steps on
