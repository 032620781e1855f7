"""srms_core.model.geometry: the undeformed arm, checked against hand-placed points and the
invariants of a rigid chain (link lengths, angles), not against itself."""
import math

import numpy as np
import pytest

from srms_core.model.geometry import absolute_angles, rigid_arm, shoulder_position, to_base_frame, unit_vectors
from srms_core.model.arm import default_model

ARM = default_model()


def test_right_angled_arm_by_hand():
    """theta = (90, -90, 90) deg: link 1 up the y axis, link 2 along x, the end effector up."""
    a = ARM
    r = rigid_arm(a, np.radians([90.0, -90.0, 90.0]))
    np.testing.assert_allclose(r.alpha, [math.pi / 2, 0.0, math.pi / 2], atol=1e-15)
    np.testing.assert_allclose(r.joints, [[0.0, 0.0], [0.0, a.L1], [a.L2, a.L1]], atol=1e-12)  # achieved 1e-15
    np.testing.assert_allclose(r.end_effector_tip, [a.L2, a.L1 + a.L3], atol=1e-12)
    np.testing.assert_allclose(r.payload_centre, [a.L2, a.L1 + a.L3 + a.a], atol=1e-12)
    lines, xs = r.centre_lines(a, 5)
    np.testing.assert_allclose(lines[0][:, 1], np.linspace(0.0, a.L1, 5), atol=1e-12)
    np.testing.assert_allclose(lines[1][-1], r.joints[2], atol=1e-12)
    assert xs[1][-1] == a.L2


def test_rigid_chain_invariants_on_a_shuttle_pose():
    """Random joint angles and Shuttle poses: the link lengths, the payload offset and
    the absolute angle of each segment (phi plus the joint angles summed) hold."""
    rng = np.random.default_rng(4)
    theta = rng.uniform(-3.0, 3.0, size=(7, 3))
    pose = np.column_stack([rng.normal(size=(7, 2)), rng.uniform(-3.0, 3.0, 7)])
    o1 = shoulder_position(ARM, pose)
    r = rigid_arm(ARM, theta, pose[:, 2], o1)
    # O1 sits dy from the Shuttle's centre of mass, along the Shuttle axis
    np.testing.assert_allclose(np.linalg.norm(pose[:, :2] - o1, axis=1), ARM.dy, rtol=1e-14)
    segments = [(r.joints[:, 1] - r.joints[:, 0], ARM.L1, 0), (r.joints[:, 2] - r.joints[:, 1], ARM.L2, 1),
                (r.payload_centre - r.joints[:, 2], ARM.L3 + ARM.a, 2),
                (r.end_effector_tip - r.joints[:, 2], ARM.L3, 2)]
    for d, length, k in segments:
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), length, rtol=1e-13)     # achieved 2e-16
        angle = np.arctan2(d[:, 1], d[:, 0])
        expect = pose[:, 2] + theta[:, :k + 1].sum(axis=1)
        np.testing.assert_allclose(np.angle(np.exp(1j * (angle - expect))), 0.0, atol=1e-12)
    # one configuration at a time gives the same points (the vectorised path is not another formula)
    for i in range(7):
        one = rigid_arm(ARM, theta[i], pose[i, 2], o1[i])
        np.testing.assert_allclose(one.payload_centre, r.payload_centre[i], rtol=0, atol=1e-13)
    np.testing.assert_array_equal(absolute_angles(theta[0]), np.cumsum(theta[0]))


def test_unit_vectors_and_base_frame():
    e, n = unit_vectors(0.3)
    assert e @ n == pytest.approx(0.0, abs=1e-16) and e[0] == math.cos(0.3) and n[0] == -math.sin(0.3)
    E, N = unit_vectors(np.array([[0.3, 1.0]]))
    assert E.shape == N.shape == (1, 2, 2)
    np.testing.assert_allclose(E[0, 0], e, rtol=1e-15)
    # a point along the Shuttle attitude lies on the body x axis
    phi, origin = 0.7, np.array([1.0, -2.0])
    p = origin + 3.0 * unit_vectors(phi)[0] + 0.5 * unit_vectors(phi)[1]
    np.testing.assert_allclose(to_base_frame(p, origin, phi), [[3.0, 0.5]], atol=1e-14)
