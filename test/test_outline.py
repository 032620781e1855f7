"""srms_core.sim.outline: one deflected outline for the figures, ~/mode_shapes and ~/arm_shape."""
import math

import numpy as np
import pytest

from srms_core.api import figures
from srms_core.sim.simulator import Simulator
from srms_core.reduced.profiles import SmoothBangBang
from srms_core.modes.shapes import compute_modes
from srms_core.sim.outline import deflected_outline
from srms_core.model.arm import default_model


@pytest.fixture(scope="module")
def arm():
    return default_model()


def test_mode_outline_uses_the_exact_payload_motion(arm):
    ms = compute_modes(arm, 3)
    for m in range(3):
        o = deflected_outline(ms, m, 2.5)
        ux, uy, phi = ms.payload_motion(m)
        rigid = deflected_outline(arm)
        assert o.payload_rotation == pytest.approx(2.5 * phi, rel=1e-9, abs=1e-14)  # angles ~1.6 rad subtracted
        np.testing.assert_allclose(o.payload - rigid.payload, 2.5 * np.array([ux, uy]), atol=1e-12)
        np.testing.assert_allclose(o.end_effector[0] - rigid.end_effector[0], 2.5 * ms.o3_translation(m), atol=1e-12)
        np.testing.assert_array_equal(figures.arm_outline(arm, ms, m, 2.5), o.polyline())
    # mode 3: a slope of the 21 sampled points of link 2 plus r3 (the old markers) is not the rotation
    x = np.linspace(0.0, arm.L2, 21)
    w = ms.link_shape(2, 2, x)
    sampled = (w[-1] - w[-2]) / (x[-1] - x[-2]) + ms.joint_deflection(2)[2]
    assert abs(sampled - ms.payload_motion(2)[2]) > abs(ms.payload_motion(2)[2])


def test_amplitude_scales_the_largest_drawn_displacement(arm):
    ms = compute_modes(arm, 2)
    o, rigid = deflected_outline(ms, 1, None, amplitude=0.5), deflected_outline(arm)
    d = np.vstack([o.links[0] - rigid.links[0], o.links[1] - rigid.links[1], o.end_effector - rigid.end_effector,
                   [o.payload - rigid.payload]])
    assert np.linalg.norm(d, axis=1).max() == pytest.approx(0.5, rel=1e-12)


@pytest.mark.parametrize("base", ["fixed", "free"])
def test_state_outline_is_the_simulated_arm(arm, base):
    sim = Simulator(arm.with_configuration(base=base))
    sim.set_locked(0, False)
    sim.set_profile(0, "effort", SmoothBangBang(2000.0, 10.0))
    sim.advance(12.0)
    st = sim.state()
    o, rigid = deflected_outline(sim), deflected_outline(sim, scale=0.0)
    np.testing.assert_allclose(o.payload - rigid.payload, st.tip_deflection[:2], atol=1e-12)
    np.testing.assert_allclose(o.end_effector[1] - rigid.end_effector[1], st.ee_tip_deflection[:2], atol=1e-12)
    assert np.abs(st.tip_deflection).max() > 1e-3  # a visibly bent arm
    # continuous centre line: each link ends at the next joint
    np.testing.assert_allclose(o.links[0][-1], o.links[1][0], atol=1e-12)
    np.testing.assert_allclose(o.links[1][-1], o.end_effector[0], atol=1e-12)
    np.testing.assert_allclose(rigid.joints[0], [0.0, 0.0], atol=1e-12)
    assert rigid.payload_angle == pytest.approx(st.theta.sum())
    big = deflected_outline(sim, scale=10.0)
    np.testing.assert_allclose(big.payload - rigid.payload, 10 * st.tip_deflection[:2], atol=1e-10)


def test_bad_arguments(arm):
    with pytest.raises(ValueError, match="source"):
        deflected_outline("arm")
    with pytest.raises(ValueError, match="n must"):
        deflected_outline(arm, n=1)
    ms = compute_modes(arm, 1)
    for kwargs, match in (({"scale": "2"}, r"^scale must be a finite number"),
                          ({"scale": None, "amplitude": -1.0}, r"^amplitude must be a finite number > 0 \[m\]"),
                          ({"scale": None, "amplitude": math.nan}, "amplitude")):
        with pytest.raises(ValueError, match=match):
            deflected_outline(ms, 0, **kwargs)
