"""Reduced dynamics: the tangent-frame Lagrange model (Eqs. 27-28) with its mass matrix, forces
and linearisation; joints (brakes, drives, servos) and setpoint profiles.

The names below load on first use (:mod:`srms_core.exports`)."""
from ..exports import lazy_exports

#: submodule -> its public names
PUBLIC = {
    "tangent_model": ("ReducedModel",),
    "joints": ("DriveParams", "Drives"),
    "profiles": ("Profile", "StepBangBang", "SmoothBangBang", "read_command_file"),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, PUBLIC)
