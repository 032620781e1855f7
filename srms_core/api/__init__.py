"""The API layer: every JSON report (schemas in msg_docs/json.md) and CLI helper.

The numerical modules below it return arrays and dataclasses only; the CLI
(``srms_core.__main__``) and the ROS nodes call these functions and print or
serve what they return.  One module per subject:

- ``modal``: frequencies, modes, Table 1 (the exact modal analysis)
- ``lagrange``: frequencies of the linearised reduced model (Eq. 28), ``omega_lag``
- ``calibration``: the calibration report, its text, the fitted parameter file
- ``sweep`` (with ``sweep_output``): design-study runs and their files, ``srms sweep``
- ``uncertainty``: frequency distributions from a calibration (``srms.uncertainty/1``)
- ``simulation``: the simulation report and its files (``srms simulate``)

Only ``modal`` is imported with the package; the other subjects' names are loaded on
first use, so that a report of one subject does not import the others' dependencies
(the reduced model's and the simulator's numba kernels: 130 MB more peak memory for a
calibration that only reads a bad file).
"""
import importlib

from .modal import *  # noqa: F401,F403
from .modal import __all__ as _modal_all

#: subject module -> the public names it provides (each module's ``__all__``)
LAZY = {
    "lagrange": ("omega_lag", "lagrange_report"),
    "calibration": ("calibration_report", "calibration_text", "write_params", "run_calibration"),
    "sweep": ("run_sweep", "run_sweep_to_stream", "sweep_cli"),
    "sweep_output": ("CsvOutput", "JsonOutput", "output_writer"),
    "uncertainty": ("run_uncertainty", "uncertainty_text", "uncertainty_figure"),
    "simulation": ("simulate_report", "series_to_csv", "parse_bang_bang", "parse_rate"),
}

__all__ = list(_modal_all) + [n for names in LAZY.values() for n in names]


def __getattr__(name):
    for module, names in LAZY.items():
        if name in names:
            return getattr(importlib.import_module(f"{__name__}.{module}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
