"""The API layer: every JSON report (schemas in msg_docs/json.md) and CLI helper.

The numerical modules below it return arrays and dataclasses only; the CLI
(``srms_core.__main__``) and the ROS nodes call these functions and print or
serve what they return.  One module per subject:

- ``modal``: frequencies, modes, Table 1 (the exact modal analysis)
- ``lagrange``: frequencies of the linearised reduced model (Eq. 28), ``omega_lag``
- ``calibration``: the calibration report, its text, the fitted parameter file
- ``sweep``: (with ``sweep_output``) design-study runs and their files, ``srms sweep``
- ``uncertainty``: frequency distributions from a calibration (``srms.uncertainty/1``)
- ``simulation``: the simulation report and its files (``srms simulate``)
"""
from .modal import *  # noqa: F401,F403
from .modal import __all__ as _modal_all
from .lagrange import *  # noqa: F401,F403
from .lagrange import __all__ as _lagrange_all
from .calibration import *  # noqa: F401,F403
from .calibration import __all__ as _calibration_all
from .sweep import *  # noqa: F401,F403
from .sweep import __all__ as _sweep_all
from .uncertainty import *  # noqa: F401,F403
from .uncertainty import __all__ as _uncertainty_all
from .simulation import *  # noqa: F401,F403
from .simulation import __all__ as _simulation_all

__all__ = []
for _names in (_modal_all, _lagrange_all, _calibration_all, _sweep_all, _uncertainty_all, _simulation_all):
    __all__ += list(_names)
