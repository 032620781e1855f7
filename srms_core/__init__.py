"""srms_core: exact vibration analysis and reduced flexible dynamics of the
Space Shuttle Remote Manipulator System (pure numpy/scipy, no ROS).

Method: Wiedemann et al., J. Sound Vib. 307 (2007) 265-279.
"""
from .params import ArmModel, SCHEMA, load_params, default_model, parse_joints, format_joints
from .eigen import frequencies
from .modes import compute_modes

__all__ = ["ArmModel", "SCHEMA", "load_params", "default_model", "parse_joints", "format_joints",
           "frequencies", "compute_modes"]
__version__ = "0.1.0"
