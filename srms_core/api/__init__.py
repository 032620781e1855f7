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
- ``reproduction`` (with ``figures``): the reproduction report, ``srms report``
- ``urdf``: the arm's URDF (``robot_description``)
- ``ensemble``: one slew over sampled parameters and configurations (``srms ensemble``)
- ``shaping``: the input-shaping report (``srms shape``) and ``simulate --shaper``

Every subject's names load on first use (:mod:`srms_core.exports`), so that a report of one
subject does not import the others' dependencies (the reduced model's and the simulator's
numba kernels: 130 MB more peak memory for a calibration that only reads a bad file).
"""
from ..exports import lazy_exports

#: subject module -> the public names it provides (each module's ``__all__``)
PUBLIC = {
    "modal": ("frequencies", "frequencies_report", "modes_report", "table1_report", "inputs_of", "fundamentals",
              "MODELS"),
    "jsonable": ("json_safe",),
    "lagrange": ("omega_lag", "lagrange_report"),
    "calibration": ("calibration_report", "calibration_text", "write_params", "run_calibration"),
    "sweep": ("run_sweep", "run_sweep_to_stream", "sweep_cli"),
    "sweep_output": ("CsvOutput", "JsonOutput", "output_writer", "check_resumable"),
    "uncertainty": ("run_uncertainty", "uncertainty_text", "uncertainty_figure", "uncertainty_cli"),
    "simulation": ("simulate_report", "series_to_csv", "parse_bang_bang", "parse_rate"),
    "reproduction": ("reproduction_markdown", "write_report"),
    "urdf": ("arm_urdf",),
    "ensemble": ("run_ensemble", "ensemble_cli"),
    "ensemble_output": ("ensemble_text", "ensemble_figure", "members_writer"),
    "shaping": ("shape_report", "shaped_profile", "shaped_command_csv", "sensitivity_figure"),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, PUBLIC)
