"""srms_core.model.validation: every rejected value names the parameter and the range."""
import math

import numpy as np
import pytest

from srms_core.model import validation as v


@pytest.mark.parametrize("value", [True, "1", None, math.nan, math.inf, -math.inf, [1.0], 0.0, 1e7 + 1])
def test_number_rejects_with_name_range_and_unit(value):
    with pytest.raises(ValueError, match=r"^duration must be a finite number in \(0, 1e\+07\] \[s\], got "):
        v.number("duration", value, 0.0, 1e7, low_open=True, unit="s")


def test_number_bounds_are_inclusive_unless_open():
    assert v.number("x", 0, 0.0, 1.0) == 0.0 and v.number("x", np.float32(1.0), 0.0, 1.0) == 1.0
    with pytest.raises(ValueError, match=r"x must be a finite number in \[0, 1\), got 1"):
        v.number("x", 1, 0.0, 1.0, high_open=True)
    with pytest.raises(ValueError, match=r"omega must be a finite number > 0 \[rad/s\]"):
        v.number("omega", -1.0, 0.0, low_open=True, unit="rad/s")
    assert v.number("t", -5.0) == -5.0


@pytest.mark.parametrize("value", [True, 1.0, "2", 0, 201, np.int64(-1)])
def test_integer_rejects(value):
    with pytest.raises(ValueError, match=r"^n_modes must be a finite integer in \[1, 200\], got "):
        v.integer("n_modes", value, 1, 200)
    assert v.integer("n_modes", np.int64(200), 1, 200) == 200


def test_floats_and_choice():
    assert v.floats("1") is None and v.floats([1.0, math.nan]) is None and v.floats([1, 2], (3,)) is None
    np.testing.assert_array_equal(v.floats([1, 2], (2,)), [1.0, 2.0])
    assert v.choice("base", "free", ("fixed", "free")) == "free"
    for bad in ("Free", [1], np.zeros(2), None):
        with pytest.raises(ValueError, match=r"^base must be one of fixed, free, got "):
            v.choice("base", bad, ("fixed", "free"))
    huge = list(range(10**5))
    with pytest.raises(ValueError) as e:
        v.choice("base", huge, ("fixed", "free"))
    assert len(str(e.value)) < 200


# -- added by the reduced-model area
def test_angles_deg_name_the_parameter_or_the_angle():
    assert v.angles_deg("theta_deg", (90, np.float32(-360.0), 0.5)) == (90.0, -360.0, 0.5)
    for bad in ((90, 0), "90 0 0", 90.0, None):
        with pytest.raises(ValueError, match=r"^theta_deg must be 3 finite angles in \[-360, 360\] deg, got "):
            v.angles_deg("theta_deg", bad)
    for bad, i in (((90, math.nan, 0), 1), ((0, 0, 360.5), 2), ((True, 0, 0), 0), (("1", 0, 0), 0)):
        with pytest.raises(ValueError, match=rf"^modes_at_deg\[{i}\] must be a finite number in \[-360, 360\] \[deg\]"):
            v.angles_deg("modes_at_deg", bad)


# -- added by the tools area (calibration, batch, sweep) --------------------------------------
def test_max_modes_is_the_limit_of_every_solver(arm):
    """MAX_MODES is accepted by the checks of the scalar and the batched solver and the
    calibration's mode numbers, MAX_MODES + 1 refused by each, naming n_modes / mode."""
    from srms_core.exact.batch import batch_frequencies
    from srms_core.studies.calibration import Measurement
    from srms_core.exact.eigen import frequencies
    assert v.MAX_MODES == 200
    for solve in (lambda n: frequencies(arm, n), lambda n: batch_frequencies([arm], n)):
        with pytest.raises(ValueError, match=r"n_modes must be a.* integer in \[1, 200\]"):
            solve(v.MAX_MODES + 1)
    assert Measurement("1-1-1", "fixed", (90, 0, 0), v.MAX_MODES, 1.0).mode == 200
    with pytest.raises(ValueError, match=r"mode \(1-based flexible mode number\) must be a finite integer"):
        Measurement("1-1-1", "fixed", (90, 0, 0), v.MAX_MODES + 1, 1.0)

# -- added by the modal area
def test_instance_names_the_class_and_the_type_given():
    assert v.instance("arm", 1.5, float) == 1.5
    with pytest.raises(ValueError, match=r"^arm must be an instance of ArmModel, got dict$"):
        from srms_core import ArmModel
        v.instance("arm", {}, ArmModel)
