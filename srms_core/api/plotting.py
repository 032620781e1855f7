"""matplotlib (optional extra ``plots``) for every figure of the API layer, without the
solvers: a command refuses its bad input before the figures' dependencies (the reduced
model's numba kernels, :mod:`srms_core.api.figures`) are loaded."""
from __future__ import annotations

__all__ = ["available", "pyplot"]


def available() -> bool:
    """True when matplotlib can be imported."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (files only, no display)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt
