"""Hypothesis strategies of valid arm parameters (shared by the property tests)."""
from hypothesis import strategies as st


def positive(lo, hi):
    """Finite floats in [lo, hi]."""
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def arm_values(joints: bool = False):
    """Dictionaries {dotted parameter name: value} of valid arms, any brakes, base and
    joint angles (theta2, theta3 within +-150 deg); ``joints``: also the joint
    springs and gear inertias."""
    fields = {
        "link1.length": positive(3, 10), "link2.length": positive(3, 10),
        "link1.mass_per_length": positive(1, 20), "link2.mass_per_length": positive(1, 20),
        "link1.flexural_rigidity": positive(1e5, 1e7), "link2.flexural_rigidity": positive(1e5, 1e7),
        "end_effector.length": positive(0, 3), "payload.mass": positive(10, 5e4),
        "payload.inertia": positive(10, 1e6), "payload.offset": positive(0, 3),
        "shuttle.mass": positive(1e3, 1e5), "shuttle.inertia": positive(1e4, 1e7), "shuttle.offset": positive(0, 20),
        "configuration.locked": st.tuples(st.booleans(), st.booleans(), st.booleans()),
        "configuration.base": st.sampled_from(["fixed", "free"]),
        "configuration.theta_deg": st.tuples(positive(-180, 180), positive(-150, 150), positive(-150, 150)),
    }
    if joints:
        fields["joints.locked_stiffness"] = st.tuples(*(positive(1e4, 1e8) for _ in range(3)))
        fields["joints.gear_inertia"] = st.tuples(*(positive(0, 5e3) for _ in range(3)))
    return st.fixed_dictionaries(fields)
