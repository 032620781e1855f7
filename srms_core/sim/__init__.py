"""Simulation: the stepping :class:`Simulator` of the reduced model (generalised-alpha with error
control, compiled kernels optional), the reference method, slew scenarios and time series.

The names below load on first use (:mod:`srms_core.exports`)."""
from ..exports import lazy_exports

#: submodule -> its public names
PUBLIC = {
    "simulator": ("Simulator", "SimState", "History", "IntegrationError"),
    "settings": ("SimulatorSettings",),
    "scenarios": ("run", "Series", "bang_bang_slew", "smooth_bang_bang_slew", "rate_slew"),
    "outline": ("deflected_outline",),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, PUBLIC)
