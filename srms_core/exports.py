"""Lazy public names of a package (PEP 562): the one way srms_core defers an import.

Each subpackage's ``__init__`` names its public objects in a table ``PUBLIC`` (submodule ->
names) and hands it to :func:`lazy_exports`. A name, or a submodule reached as an attribute
(``srms_core.exact.certify``), is imported on first use only, so that the CLI answers bad
input before scipy or numba are loaded, and a subject of the API does not import another's
dependencies (the simulator's numba kernels: 130 MB more peak memory).
"""
from __future__ import annotations

import importlib

__all__ = ["lazy_exports"]


def lazy_exports(package: str, public: dict[str, tuple[str, ...]]):
    """(``__getattr__``, ``__dir__``, ``__all__``) of ``package`` whose public names are
    ``public`` (submodule name -> the names it defines)."""
    owner = {name: module for module, names in public.items() for name in names}

    def __getattr__(name):
        if name in owner:
            return getattr(importlib.import_module(f"{package}.{owner[name]}"), name)
        if not name.startswith("_"):
            try:
                return importlib.import_module(f"{package}.{name}")
            except ModuleNotFoundError as e:
                if e.name != f"{package}.{name}":
                    raise
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(owner) | set(public))

    return __getattr__, __dir__, list(owner)
