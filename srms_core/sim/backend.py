"""The two arithmetic backends of the simulator, with the same methods: :class:`NumpyBackend`
(numpy and scipy, always there) and :class:`NumbaBackend` (the compiled kernels of
:mod:`srms_core.sim.fast_step`, with numba).  :func:`backend_for` selects one per set of
equations, once (:class:`srms_core.sim.equations.Equations` keeps it as ``backend``);
``test/test_kernels.py`` checks that both give the same numbers.
"""
from __future__ import annotations

from . import fast_step
from .error_modes import error_ratio
from .readout import hermite

__all__ = ["NumpyBackend", "NumbaBackend", "NUMPY", "NUMBA", "backend_for"]


class NumpyBackend:
    """numpy and scipy: GeneralizedAlpha's Newton loop in Python, the numpy error norm and
    sample interpolant."""

    name = "numpy"

    def kernels(self, eq):
        """The configuration's arrays for a compiled Newton iteration (None: the Python loop)."""
        return None

    def error_ratio(self, w, B, nf, nr, q, q_ref, qd, e, atol, rtol, floor_frac, resolve_frac, resolve_max):
        """:func:`srms_core.sim.error_modes.error_ratio`."""
        return error_ratio(w, B, nf, nr, q, q_ref, qd, e, atol, rtol, floor_frac, resolve_frac, resolve_max)

    def hermite(self, q0, v0, a0, q1, v1, a1, h, s, cubic=None):
        """:func:`srms_core.sim.readout.hermite`."""
        return hermite(q0, v0, a0, q1, v1, a1, h, s, cubic)


class NumbaBackend(NumpyBackend):
    """The compiled kernels (numba): one call per Newton iteration of a step, per error
    norm and per step's samples."""

    name = "numba"

    def kernels(self, eq):
        return fast_step.Compiled(eq)

    def error_ratio(self, w, B, nf, nr, q, q_ref, qd, e, atol, rtol, floor_frac, resolve_frac, resolve_max):
        return fast_step.error_ratio(w, B, nf, nr, q, q_ref, qd, e, atol, rtol, floor_frac, resolve_frac,
                                     resolve_max)

    def hermite(self, q0, v0, a0, q1, v1, a1, h, s, cubic=None):
        return hermite(q0, v0, a0, q1, v1, a1, h, s, cubic, compiled=True)


NUMPY = NumpyBackend()
#: the compiled backend, None without numba
NUMBA = NumbaBackend() if fast_step.AVAILABLE else None


def backend_for(model):
    """The backend of a reduced model: the compiled one where numba is available and the
    model has the sparse inertia expansion the kernels take, numpy otherwise."""
    return NUMBA if NUMBA is not None and model.sparse_expansion is not None else NUMPY
