"""Shared fixtures: canonical parametrised models reused across the core tests."""
import pytest

import installed  # noqa: F401 -- under colcon test: the subprocesses run the install (test/installed.py)

from srms_core import default_model


@pytest.fixture(scope="session")
def arm():
    """The shipped default data set (1-1-1, fixed base, theta = 90, 0, 0 deg)."""
    return default_model()


def beam_limit(arm, joint1_locked=True, base="fixed", n_modes=None):
    """The arm reduced to one uniform beam of length L1 + L2: equal links, joint 2 rigid,
    negligible payload. Joint 1 stiff (clamped) or unlocked without gear inertia (pinned);
    a free base with a negligible Shuttle leaves the beam's own root free."""
    L = arm.L1 + arm.L2
    return arm.with_values({
        "link2.mass_per_length": arm.m1, "link2.flexural_rigidity": arm.EI1,
        "payload.mass": 1e-12, "payload.inertia": 1e-12, "payload.offset": 0.0,
        "end_effector.length": 0.0,
        "shuttle.mass": 1e-12, "shuttle.inertia": 1e-12, "shuttle.offset": 0.0,
        "joints.locked_stiffness": (1e17, 1e17, 1e17),
        "joints.gear_inertia": (0.0, 0.0, 0.0),
        "configuration.locked": (joint1_locked, True, True),
        "configuration.base": base,
        "configuration.theta_deg": (90.0, 0.0, 0.0),
    }), L
