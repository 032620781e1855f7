"""srms_core: exact vibration analysis and reduced flexible dynamics of the
Space Shuttle Remote Manipulator System (pure numpy/scipy, no ROS).

Method: Wiedemann et al., J. Sound Vib. 307 (2007) 265-279.
"""
from .params import ArmModel, SCHEMA, load_params, default_model, parse_joints, format_joints


def __getattr__(name):
    """frequencies and compute_modes on first use: scipy is not imported before it is
    needed (a CLI answering bad input at once)."""
    if name == "frequencies":
        from .spectra import frequencies
        return frequencies
    if name == "compute_modes":
        from .modes import compute_modes
        return compute_modes
    raise AttributeError(f"module 'srms_core' has no attribute {name!r}")


__all__ = ["ArmModel", "SCHEMA", "load_params", "default_model", "parse_joints", "format_joints",
           "frequencies", "compute_modes"]
__version__ = "0.1.0"
