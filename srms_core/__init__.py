"""srms_core: exact vibration analysis and reduced flexible dynamics of the
Space Shuttle Remote Manipulator System (pure numpy/scipy, no ROS).

Method: Wiedemann et al., J. Sound Vib. 307 (2007) 265-279. The layers, bottom to top, are
the subpackages ``model`` (parameters), ``exact`` (exact modal analysis), ``modes`` (shapes
and fits), ``reduced`` (the tangent-frame Lagrange model), ``sim`` (the simulator), ``studies``
(calibration, sweeps, uncertainty) and ``api`` (JSON reports); ``cli`` is the command line.
The names below load on first use (scipy is not imported before it is needed, so that the CLI
answers bad input at once).

>>> import srms_core
>>> arm = srms_core.default_model()
>>> spectrum = srms_core.frequencies(arm, 2)      # 1-1-1, fixed base, theta = (90, 0, 0) deg
>>> [round(float(w), 3) for w in spectrum.omega]   # rad/s; the paper's Table 1 prints 0.17
[0.171, 1.022]
"""
from .exports import lazy_exports

#: submodule -> its public names
PUBLIC = {
    "model.arm": ("ArmModel", "load_params", "default_model"),
    "model.schema": ("SCHEMA", "parse_joints", "format_joints"),
    "exact.spectra": ("frequencies",),
    "modes.shapes": ("compute_modes",),
    "sim.simulator": ("Simulator",),
    "studies.sweep": ("solve_chunk",),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, PUBLIC)
__version__ = "0.1.0"
