"""Many configurations as arrays: lock patterns, bases, angles and parameter overrides.

A :class:`CaseSet` holds every parameter of the schema (:data:`srms_core.model.arm.SCHEMA`)
as one array per name, one row per case: floats ``(B,)``, 3-vectors ``(B, 3)``,
``configuration.locked`` ``(B, 3)`` bool, ``configuration.base`` ``(B,)`` str and
``configuration.theta_deg`` ``(B, 3)`` [deg].  It is validated with the same ranges
as :class:`~srms_core.model.arm.ArmModel`, vectorised, and names the parameter and the
row of the first bad value.
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from .arm import SCHEMA, SPEC_BY_NAME, ArmModel, ParamSpec

__all__ = ["CaseSet"]

_NUMERIC = tuple(s.name for s in SCHEMA if s.kind in ("float", "float3"))


def _bad_rows(spec: ParamSpec, v: np.ndarray) -> np.ndarray:
    """Boolean (B,) of rows whose value(s) violate the spec's range."""
    ok = spec.admits(v)
    return ~ok if v.ndim == 1 else ~ok.all(axis=1)


class CaseSet:
    """Validated configurations and parameters of B cases.

    Parameters
    ----------
    values : mapping
        Schema name -> array with one row per case (see the module docstring).
        Every schema name must be present.

    Raises
    ------
    ValueError
        A missing or unknown name, a wrong shape or length, or a value outside
        the allowed range; the message names the parameter, the (0-based) row
        and the range.
    """

    def __init__(self, values: Mapping[str, Any]):
        unknown = sorted(set(values) - set(SPEC_BY_NAME))
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown}; known: {', '.join(SPEC_BY_NAME)}")
        missing = [s.name for s in SCHEMA if s.name not in values]
        if missing:
            raise ValueError(f"missing parameter(s) {missing}")
        n = None
        out = {}
        for spec in SCHEMA:
            v = values[spec.name]
            if spec.kind == "choice":
                v = np.asarray(v, dtype=object)
            elif spec.kind == "bool3":
                v = np.asarray(v)
                if v.dtype != bool:
                    raise ValueError(f"{spec.name} must be an array of booleans (true = locked), "
                                     f"got dtype {v.dtype}")
            else:
                try:
                    v = np.asarray(v, dtype=float)
                except (TypeError, ValueError):
                    raise ValueError(f"{spec.name} must be numbers: {spec.range_text()} [{spec.unit}]") from None
            want = 1 if spec.kind in ("float", "choice") else 2
            if v.ndim != want or (want == 2 and v.shape[1] != 3):
                shape = "(B,)" if want == 1 else "(B, 3)"
                raise ValueError(f"{spec.name} must have shape {shape}, got {v.shape}")
            if n is None:
                n = len(v)
            elif len(v) != n:
                raise ValueError(f"{spec.name} has {len(v)} rows, expected {n} (one per case)")
            if spec.kind == "choice":
                bad = ~np.isin(v, spec.choices)
            elif spec.kind == "bool3":
                bad = np.zeros(len(v), dtype=bool)
            else:
                bad = _bad_rows(spec, v)
            if np.any(bad):
                i = int(np.flatnonzero(bad)[0])
                got = v[i].tolist() if isinstance(v[i], np.ndarray) else v[i]
                unit = f" [{spec.unit}]" if spec.unit else ""
                raise ValueError(f"{spec.name} in row {i} must be {spec.range_text()}{unit}, got {got!r}")
            v = v.copy()
            v.setflags(write=False)
            out[spec.name] = v
        self.values = out
        self.n = int(n)

    # -- construction ----------------------------------------------------------
    @classmethod
    def from_arms(cls, arms: Sequence[ArmModel]) -> "CaseSet":
        """One row per :class:`ArmModel` (already validated)."""
        arms = list(arms)
        if not arms:
            raise ValueError("no cases: give at least one configuration")
        for i, a in enumerate(arms):
            if not isinstance(a, ArmModel):
                raise ValueError(f"case {i} must be an ArmModel, got {type(a).__name__}")
        return cls({s.name: [a.values[s.name] for a in arms] for s in SCHEMA})

    @classmethod
    def from_arrays(cls, base: ArmModel, n: int | None = None, **columns) -> "CaseSet":
        """Cases that differ from ``base`` in the given columns.

        Parameters
        ----------
        base : ArmModel
            Every parameter not given takes its value here.
        n : int, optional
            Number of cases (default: the length of the columns).
        **columns
            Schema names with ``__`` for the dot (``payload__mass=...``), or the
            short forms ``locked`` (B, 3) bool, ``base_name`` (B,) of 'fixed'/'free',
            ``theta_deg`` (B, 3) [deg].
        """
        alias = {"locked": "configuration.locked", "base_name": "configuration.base",
                 "theta_deg": "configuration.theta_deg"}
        given = {alias.get(k, k.replace("__", ".")): v for k, v in columns.items()}
        unknown = sorted(set(given) - set(SPEC_BY_NAME))
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown}; known: {', '.join(SPEC_BY_NAME)}")
        if n is None:
            lengths = {len(np.asarray(v, dtype=object if k == 'configuration.base' else None))
                       for k, v in given.items()}
            if len(lengths) != 1:
                raise ValueError(f"columns have different lengths {sorted(lengths)}: one row per case")
            n = lengths.pop()
        vals = {}
        for s in SCHEMA:
            if s.name in given:
                vals[s.name] = given[s.name]
            else:
                b = base.values[s.name]
                vals[s.name] = [b] * n
        return cls(vals)

    # -- access ------------------------------------------------------------------
    def __len__(self) -> int:
        return self.n

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[name]

    def arm(self, i: int) -> ArmModel:
        """The :class:`ArmModel` of row ``i``."""
        def py(v):
            if isinstance(v, np.ndarray):
                return tuple(x.item() for x in v)
            return v.item() if hasattr(v, "item") else v
        return ArmModel({k: py(v[i]) for k, v in self.values.items()})

    def subset(self, idx) -> "CaseSet":
        """The cases ``idx`` (indices or boolean mask), in that order."""
        out = object.__new__(CaseSet)
        out.values = {k: v[idx] for k, v in self.values.items()}
        out.n = len(next(iter(out.values.values())))
        return out

    @property
    def free(self) -> np.ndarray:
        """(B,) bool: free-floating Shuttle."""
        return self.values["configuration.base"] == "free"

    @property
    def locked(self) -> np.ndarray:
        """(B, 3) bool: brake on."""
        return self.values["configuration.locked"]

    @property
    def theta(self) -> np.ndarray:
        """(B, 3) joint angles [rad]."""
        return np.radians(self.values["configuration.theta_deg"])

    def n_near_zero(self) -> np.ndarray:
        """(B,) near-zero modes of the full model: one per unlocked joint, 3 for a free base
        (as :func:`srms_core.exact.eigen.n_near_zero`)."""
        return (~self.locked).sum(axis=1) + 3 * self.free
