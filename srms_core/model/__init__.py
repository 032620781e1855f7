"""Model data: the arm's parameters in SI units (:class:`ArmModel`, immutable), the parameter
schema (one source of names, units, ranges and defaults), the bounded YAML reader, input
validation, the undeformed geometry, batches of configurations and the paper's printed tables.

The names below load on first use (:mod:`srms_core.exports`)."""
from ..exports import lazy_exports

#: submodule -> its public names
PUBLIC = {
    "arm": ("ArmModel", "load_params", "default_model", "default_params_path"),
    "schema": ("SCHEMA", "ParamSpec", "parse_joints", "format_joints", "BASES"),
    "cases": ("CaseSet",),
    "geometry": ("rigid_arm", "RigidArm"),
    "yaml_reader": ("load_yaml",),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, PUBLIC)
