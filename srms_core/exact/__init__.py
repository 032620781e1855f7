"""Exact modal analysis: the Euler-Bernoulli members and the transcendental system matrix
(Eqs. 1-25, full and paper formulations), certified mode counts and roots, the batched solver.

The names below load on first use (:mod:`srms_core.exports`)."""
from ..exports import lazy_exports

#: submodule -> its public names
PUBLIC = {
    "spectra": ("frequencies", "MODELS"),
    "eigen": ("Spectrum", "mode_count"),
    "paper_model": ("paper_frequencies", "paper_mode"),
    "batch": ("batch_frequencies", "BatchResult"),
    "certify": ("NumericalError", "domain_warnings"),
    "system_matrix": ("FullModel",),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, PUBLIC)
