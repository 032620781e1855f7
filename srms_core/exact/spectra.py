"""Natural frequencies of either formulation: the one place that chooses between the
exact full model (:mod:`srms_core.exact.eigen`, certified) and the paper's determinant
(:mod:`srms_core.exact.paper_model`, Eqs. 1-25 as printed).  The API (``srms_core.api``)
re-exports it; the calibration fits with either model through it."""
from __future__ import annotations

import numpy as np

from ..model import validation
from ..model.arm import ArmModel
from . import eigen
from .certify import TIME_LIMIT
from .eigen import Spectrum, check_n_modes, separation_warnings
from .paper_model import paper_frequencies

__all__ = ["MODELS", "frequencies"]

#: The frequency models: the exact full model (srms_core.exact.eigen) and the paper's determinant
#: (srms_core.exact.paper_model).
MODELS = ("full", "paper")


def frequencies(arm: ArmModel, n_modes: int = 5, model: str = "full",
                time_limit: float = TIME_LIMIT) -> Spectrum:
    """First ``n_modes`` flexible natural frequencies and the near-zero modes of ``model``.

    Parameters
    ----------
    arm : ArmModel
    n_modes : int
        Number of flexible frequencies, 1..200 (:data:`srms_core.exact.eigen.MAX_MODES`).
    model : {'full', 'paper'}
        The exact full model (:func:`srms_core.exact.eigen.frequencies`, certified) or the
        paper's determinant (:func:`srms_core.exact.paper_model.paper_frequencies`, never
        ``count_checked``).
    time_limit : float
        Bound on the full model's computation [s].

    Returns
    -------
    Spectrum
    """
    validation.instance("arm", arm, ArmModel)
    n_modes = check_n_modes(n_modes)
    validation.choice("model", model, MODELS)
    if model == "full":
        return eigen.frequencies(arm, n_modes, time_limit=time_limit)
    omega, nz = paper_frequencies(arm, n_modes=n_modes)
    return Spectrum(np.asarray(omega), np.asarray(nz), "paper", False, separation_warnings(nz, omega))
