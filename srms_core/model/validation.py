"""Input validation: the one place that turns a caller's value into a checked
number, integer, array or choice, or raises the ``ValueError`` that names the
parameter, its allowed range and unit, and a short excerpt of what was given.

Every public entry point of the core checks its arguments with these helpers,
so a bad value never reaches numpy (whose own messages name no parameter).
"""
from __future__ import annotations

import math

import numpy as np

from .yaml_reader import excerpt

__all__ = ["number", "integer", "floats", "choice", "interval"]

_REAL = (int, float, np.integer, np.floating)


def interval(low: float, high: float, low_open: bool, high_open: bool) -> str:
    """The allowed range as text: ``(0, 1e7]``, ``> 0``, ``>= 0`` or ``any``."""
    if math.isinf(high) and math.isinf(low):
        return "any"
    if math.isinf(high):
        return f"{'>' if low_open else '>='} {low:g}"
    if math.isinf(low):
        return f"{'<' if high_open else '<='} {high:g}"
    return f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"


def _message(name, kind, low, high, low_open, high_open, unit, value) -> str:
    rng = interval(low, high, low_open, high_open)
    where = "" if rng == "any" else (f" {rng}" if rng[0] in "<>" else f" in {rng}")
    units = f" [{unit}]" if unit else ""
    return f"{name} must be a finite {kind}{where}{units}, got {excerpt(value)}"


def number(name: str, value, low: float = -math.inf, high: float = math.inf, *,
           low_open: bool = False, high_open: bool = False, unit: str = "") -> float:
    """``value`` as a finite float in the given range, or ValueError naming ``name``.

    Booleans, strings, None and non-finite values are rejected; the bounds are
    inclusive unless ``low_open`` / ``high_open``.
    """
    ok = not isinstance(value, bool) and isinstance(value, _REAL)
    if ok:
        x = float(value)
        ok = math.isfinite(x) and (x > low if low_open else x >= low) and (x < high if high_open else x <= high)
    if not ok:
        raise ValueError(_message(name, "number", low, high, low_open, high_open, unit, value))
    return x


def integer(name: str, value, low: int, high: float = math.inf) -> int:
    """``value`` as an int in [low, high], or ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
        raise ValueError(_message(name, "integer", low, high, False, False, "", value))
    return int(value)


def floats(value, shape=None):
    """``value`` as a finite float array (of ``shape`` if given), or None: the callers
    raise the ValueError that names their parameter (numpy's own would not)."""
    if isinstance(value, (str, bytes)):
        return None
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return None
    if (shape is not None and a.shape != shape) or not np.all(np.isfinite(a)):
        return None
    return a


def choice(name: str, value, allowed):
    """``value`` if it is one of ``allowed``, or ValueError listing them."""
    try:
        ok = value in allowed
    except (TypeError, ValueError):            # unhashable, or an array's ambiguous truth
        ok = False
    if not ok:
        raise ValueError(f"{name} must be one of {', '.join(map(str, allowed))}, got {excerpt(value)}")
    return value


# -- added by the reduced-model area
__all__ += ["angles_deg"]


def angles_deg(name: str, value, count: int = 3) -> tuple:
    """``value`` as a tuple of ``count`` finite angles in [-360, 360] deg, or ValueError
    naming ``name`` (the whole value) or ``name[i]`` (one angle)."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != count:
        raise ValueError(f"{name} must be {count} finite angles in [-360, 360] deg, got {excerpt(value)}")
    return tuple(number(f"{name}[{i}]", v, -360.0, 360.0, unit="deg") for i, v in enumerate(value))


# -- added by the tools area (calibration, batch, sweep) --------------------------------------
#: Most flexible modes per case that a solver returns (the limit of
#: :func:`srms_core.exact.eigen.frequencies`, shared by the batched solver, the sweep and the
#: calibration's mode numbers; the interface's bound since the first version: 200 modes of
#: the shipped arm take about 2.5 s, well inside certify.TIME_LIMIT).
MAX_MODES = 200

# -- added by the modal area (eigen, modes, paper model)
__all__ += ["instance"]


def instance(name: str, value, cls: type):
    """``value`` if it is an instance of ``cls``, or ValueError naming ``name``, the
    class wanted and the type given."""
    if not isinstance(value, cls):
        raise ValueError(f"{name} must be an instance of {cls.__name__}, got {type(value).__name__}")
    return value
