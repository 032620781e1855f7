"""Measured natural frequencies for the calibration (:mod:`srms_core.studies.calibration`).

A measurement file (YAML, format in ``msg_docs/calibration.md``) lists natural
frequencies of the arm in several configurations (joint brakes, base, angles), each
with its 1-sigma uncertainty; :func:`load_measurements` reads one through the bounded
YAML reader and :func:`parse_measurements` validates it, naming the case and the key of
any bad value.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from typing import Any, Iterable, Mapping

from ..model.arm import BASES, format_joints, parse_joints, read_yaml, validate_value
from ..model.validation import MAX_MODES, choice, integer, number
from ..model.yaml_reader import excerpt

__all__ = ["Measurement", "parse_measurements", "load_measurements", "example_measurements_path",
           "DEFAULT_SIGMA_RAD_S", "OMEGA_RANGE_RAD_S"]

#: Default measurement uncertainty [rad/s]: half the last printed digit of a
#: two-decimal frequency (the paper's rounding).
DEFAULT_SIGMA_RAD_S = 0.005

_CASE_KEYS = ("joints", "base", "theta_deg", "mode", "omega_rad_s", "sigma_rad_s", "weight", "label")


#: Range of a measured natural frequency [rad/s]: above the near-zero modes (mechanisms,
#: rigid-body motion) and at most the solvers' search cap: NEAR_ZERO_RAD_S and
#: OMEGA_SEARCH_CAP of srms_core.exact.paper_model (not imported: it loads scipy; a test
#: keeps them equal).  The arm's flexible modes lie between 0.1 and 1e3 rad/s.
OMEGA_RANGE_RAD_S = (1e-2, 1e6)


def _positive(what: str, value) -> float:
    return number(what, value, 0.0, low_open=True)


def _omega(value) -> float:
    lo, hi = OMEGA_RANGE_RAD_S
    return number("omega_rad_s", value, lo, hi, low_open=True, unit="rad/s")


@dataclass(frozen=True)
class Measurement:
    """One measured natural frequency.

    Attributes
    ----------
    joints : str
        Brake states in paper notation, ``'1-0-1'`` (1 = locked, joint 1 first).
    base : {'fixed', 'free'}
    theta_deg : tuple of 3 float
        Joint angles [deg].
    mode : int
        Flexible mode number, 1-based (1 = fundamental, the first mode above the
        near-zero mechanism and rigid-body modes).
    omega_rad_s : float
        Measured natural frequency [rad/s], in (0.01, 1e6] (:data:`OMEGA_RANGE_RAD_S`).
    sigma_rad_s : float
        1-sigma measurement uncertainty [rad/s], > 0.
    label : str
        Free text (provenance), echoed in the report.
    """

    joints: str
    base: str
    theta_deg: tuple
    mode: int
    omega_rad_s: float
    sigma_rad_s: float = DEFAULT_SIGMA_RAD_S
    label: str = ""

    def __post_init__(self):
        object.__setattr__(self, "joints", format_joints(parse_joints(self.joints)))
        choice("base", self.base, BASES)
        object.__setattr__(self, "theta_deg", validate_value("configuration.theta_deg", self.theta_deg))
        object.__setattr__(self, "mode", integer("mode (1-based flexible mode number)", self.mode, 1, MAX_MODES))
        object.__setattr__(self, "omega_rad_s", _omega(self.omega_rad_s))
        object.__setattr__(self, "sigma_rad_s", _positive("sigma_rad_s", self.sigma_rad_s))
        object.__setattr__(self, "label", str(self.label))

    @property
    def configuration(self) -> tuple:
        """Key of the configuration (joints, base, theta_deg)."""
        return (self.joints, self.base, self.theta_deg)

    def to_dict(self) -> dict:
        """Plain dict as in the measurement file (sigma explicit)."""
        return {"label": self.label, "joints": self.joints, "base": self.base,
                "theta_deg": list(self.theta_deg), "mode": self.mode,
                "omega_rad_s": self.omega_rad_s, "sigma_rad_s": self.sigma_rad_s}


def _case_from_mapping(raw: Any, default_sigma: float) -> Measurement:
    if isinstance(raw, Measurement):
        return raw
    if not isinstance(raw, Mapping):
        raise ValueError(f"expected a mapping with keys {', '.join(_CASE_KEYS)}, got {excerpt(raw)}")
    unknown = sorted(map(str, set(raw) - set(_CASE_KEYS)))
    if unknown:
        raise ValueError(f"unknown key(s) {excerpt(unknown)}; allowed: {', '.join(_CASE_KEYS)}")
    missing = [k for k in ("joints", "base", "theta_deg", "mode", "omega_rad_s") if k not in raw]
    if missing:
        raise ValueError(f"missing key(s) {missing} (required: joints, base, theta_deg, mode, omega_rad_s)")
    if "sigma_rad_s" in raw and "weight" in raw:
        raise ValueError("give sigma_rad_s or weight, not both")
    sigma = default_sigma
    if "sigma_rad_s" in raw:
        sigma = _positive("sigma_rad_s", raw["sigma_rad_s"])
    elif "weight" in raw:
        sigma = default_sigma / math.sqrt(_positive("weight", raw["weight"]))
    return Measurement(joints=str(raw["joints"]), base=raw["base"], theta_deg=raw["theta_deg"],
                       mode=raw["mode"], omega_rad_s=raw["omega_rad_s"], sigma_rad_s=sigma,
                       label=str(raw.get("label", "")))


def parse_measurements(doc: Any, source: str = "measurements") -> list[Measurement]:
    """Measurements from a parsed measurement document.

    Parameters
    ----------
    doc : mapping or sequence
        ``{'sigma_rad_s': default, 'cases': [case, ...]}`` or a bare list of
        cases; a case is a mapping (keys ``joints, base, theta_deg, mode,
        omega_rad_s``, optional ``sigma_rad_s`` or ``weight``, ``label``) or a
        :class:`Measurement`.
    source : str
        Name used in error messages.

    Returns
    -------
    list of Measurement

    Raises
    ------
    ValueError
        Empty set, unknown keys, or an invalid value; the message names the
        case (1-based) and the key.
    """
    default_sigma = DEFAULT_SIGMA_RAD_S
    if isinstance(doc, Mapping):
        extra = sorted(map(str, set(doc) - {"sigma_rad_s", "cases"}))
        if extra:
            raise ValueError(f"{source}: unknown top-level key(s) {excerpt(extra)}; allowed: sigma_rad_s, cases")
        if "sigma_rad_s" in doc:
            default_sigma = _positive(f"{source}: sigma_rad_s", doc["sigma_rad_s"])
        cases = doc.get("cases")
    else:
        cases = doc
    if cases is None or isinstance(cases, (str, bytes, Mapping)) or not isinstance(cases, Iterable):
        if cases is None:
            raise ValueError(f"{source}: empty measurement set (no cases)")
        raise ValueError(f"{source}: 'cases' must be a list of measurement cases, got {excerpt(cases)}")
    out = []
    for i, raw in enumerate(cases):
        label = raw.get("label", "") if isinstance(raw, Mapping) else getattr(raw, "label", "")
        try:
            out.append(_case_from_mapping(raw, default_sigma))
        except ValueError as e:
            name = f" ({excerpt(str(label))[1:-1]})" if label else ""
            raise ValueError(f"{source}: case {i + 1}{name}: {e}") from None
    if not out:
        raise ValueError(f"{source}: empty measurement set (no cases)")
    return out


def example_measurements_path():
    """Path-like of the shipped example measurement file
    (``srms_core/data/measured_table1.yaml``: the paper's fixed-base entries)."""
    return resources.files("srms_core") / "data" / "measured_table1.yaml"


def load_measurements(path) -> list[Measurement]:
    """The :class:`Measurement` list of the measurement file ``path`` (str or path-like;
    YAML, format in ``msg_docs/calibration.md``), as :func:`parse_measurements` of its
    document; ValueError for an unreadable file, invalid or hostile YAML (the bounded
    reader, :func:`srms_core.model.arm.read_yaml`), an empty set or an invalid case."""
    doc = read_yaml(path, "measurement file")
    return parse_measurements(doc, f"measurement file {path!s}")

