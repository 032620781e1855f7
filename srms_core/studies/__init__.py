"""Studies: calibration against measured frequencies, design sweeps over many configurations,
uncertainty propagation and Dask chunks.

The names below load on first use (:mod:`srms_core.exports`)."""
from ..exports import lazy_exports

#: submodule -> its public names
PUBLIC = {
    "calibration": ("calibrate", "CalibrationResult", "load_measurements"),
    "study_sources": ("Study", "load_study", "grid_study", "random_study"),
    "sweep": ("solve_chunk",),
    "ensemble": ("simulate_chunk", "simulate_member"),
    "uncertainty": ("load_calibration", "FittedDistribution"),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, PUBLIC)
