"""SimulatorSettings: validated once, frozen, and the same simulator whether it is given or
built from the keywords; the simulator's one state object."""
import dataclasses

import numpy as np
import pytest

import srms_core
from srms_core.reduced.profiles import SmoothBangBang
from srms_core.sim.settings import DEFAULT_TOL, SimulatorSettings
from srms_core.sim.simulator import Simulator
from srms_core.sim.state import SimulatorState

ARM = srms_core.default_model().with_configuration(locked=(False, True, True))


def _slew(sim):
    sim.set_profile(0, "effort", SmoothBangBang(200.0, 1.0))
    return np.array([s.tip_deflection for s in sim.advance(1.0, [0.5, 1.0])])


def test_settings_or_keywords_give_the_same_simulator():
    kw = {"damping_ratio": 0.02, "rtol": 1e-5, "max_step": 0.05}
    a, b = Simulator(ARM, **kw), Simulator(ARM, settings=SimulatorSettings(**kw))
    assert a.settings() == b.settings() and a.simulator_settings == b.simulator_settings
    assert np.array_equal(_slew(a), _slew(b)) and a.statistics() == b.statistics()
    c = Simulator(ARM, settings=SimulatorSettings(**kw), rtol=1e-6)           # keywords replace fields
    assert c.rtol == 1e-6 and c.damping_ratio == 0.02


def test_settings_are_validated_normalised_and_frozen():
    s = SimulatorSettings(method="Radau")
    assert (s.method, s.reference_solver) == ("reference", "Radau")
    assert (s.rtol, s.atol) == DEFAULT_TOL["reference"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.rtol = 1e-3
    for kw, match in [({"max_frequency": -1.0}, r"max_frequency .*\(0, 1e\+09\] \[rad/s\]"),
                      ({"rtol": 1.0}, r"rtol .*\(0, 0\.1\]"), ({"step": 0.0}, r"step .*\[s\]"),
                      ({"basis": "fem"}, "basis"), ({"modes_per_link": 0}, "modes_per_link"),
                      ({"modes_at_deg": (0.0, 0.0)}, "modes_at_deg"), ({"rho_inf": 2.0}, r"rho_inf .*\[0, 1\]"),
                      ({"drive_params": "fast"}, "drive_params")]:
        with pytest.raises(ValueError, match=match):
            SimulatorSettings(**kw)
    with pytest.raises(ValueError, match="rtol"):
        s.replace(rtol=-1.0)
    with pytest.raises(ValueError, match="settings must be"):
        Simulator(ARM, settings={"rtol": 1e-6})


def test_one_state_object_holds_what_changes():
    sim = Simulator(ARM, step=0.05)
    st = sim.current
    assert isinstance(st, SimulatorState)
    assert sim.stepper.st is st and sim.inputs.st is st and sim.readout.st is st
    _slew(sim)
    assert sim.time == st.time == 1.0 and sim.n_steps == st.n_steps == 20
    sim.set_step(None, 0.02)
    assert sim.step is None and sim.max_step == 0.02 == st.max_step
    assert sim.simulator_settings.step == 0.05                                # the settings stay as built
    sim.set_locked(0, True)
    assert st.locked == (True, True, True) and st.eq.unlocked.tolist() == [False, False, False]


def test_unknown_option_and_empty_sample_list():
    """A misspelt option is a ValueError naming it (it was a TypeError); an empty list of
    sample times returns no states (it raised IndexError in the readout)."""
    from srms_core import default_model
    from srms_core.sim.simulator import Simulator
    with pytest.raises(ValueError, match="unknown Simulator option.*max_frequncy"):
        Simulator(default_model(), max_frequncy=50.0)
    sim = Simulator(default_model())
    assert sim.advance(0.1, []) == []
    assert sim.time == pytest.approx(0.1)
