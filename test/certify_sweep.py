"""Random parameter sets over the issue-12 ranges and the checks each result must pass
unless it is flagged (shared by test/test_certify.py and bench/bench_certify.py).

Checks of one case (all computed here from the code's outputs, none taken from it):

- ``agree``: frequencies() and compute_modes() give the same frequencies (<= 1e-8);
- ``count``: each frequency lies within 1e-8 of the step of the Wittrick-Williams
  count to its index (J(w (1 - 1e-8)) <= index < J(w (1 + 1e-8)), the count taken on
  the coordinate variant with the largest sign margin);
- ``mass``: generalised mass of the mass-normalised shapes = identity (<= 1e-8), by
  quadrature of the shapes, independent of the root finding;
- ``rayleigh``: Rayleigh quotient K_nn / M_nn of each shape = omega_n^2 (<= 2e-8: a
  frequency off by d moves it by 2 d);
- ``monotone``: a stiffness (mass) scaled by 1.3 raises (lowers) no frequency by more
  than 2e-8 (Rayleigh), for the perturbed set when it is certified itself;
- ``time``: the case's own computation (frequencies and modes) took less than 30 s.
"""
from __future__ import annotations

import time

import numpy as np

from srms_core import default_model
from srms_core.exact.certify import DELTA, VARIANTS, Counter
from srms_core.exact.eigen import frequencies, n_near_zero
from srms_core.modes.shapes import compute_modes

STIFFNESSES = ("link1.flexural_rigidity", "link2.flexural_rigidity", "joints.locked_stiffness")
MASSES = ("link1.mass_per_length", "link2.mass_per_length", "payload.mass", "payload.inertia",
          "shuttle.mass", "shuttle.inertia", "joints.gear_inertia")
N_MODES = 4


def _log(rng, lo, hi):
    return float(10 ** rng.uniform(np.log10(lo), np.log10(hi)))


def _angles(rng):
    th = rng.uniform(-180.0, 180.0, 3)
    if rng.random() < 0.15:          # exact folds and straight arms
        th[rng.integers(1, 3)] = rng.choice([-180.0, 180.0, 0.0])
    return tuple(float(x) for x in th)


def _configuration(rng):
    return {"configuration.locked": tuple(bool(b) for b in rng.random(3) < 0.6),
            "configuration.base": str(rng.choice(["fixed", "free"])),
            "configuration.theta_deg": _angles(rng)}


def _log0(rng, lo, hi, p_zero=0.2):
    return 0.0 if rng.random() < p_zero else _log(rng, lo, hi)


def wide_case(rng) -> dict:
    """The issue's wide ranges -- lengths 1e-2..1e3 m, EI 1..1e12 N m^2, payload 1e-4..1e8
    kg, joint stiffness 1..1e12 N m/rad (each joint), both bases, all brakes, any angles --
    and every other parameter over the certified domain (srms_core.exact.certify.DOMAIN), all
    log-uniform (offsets and gear inertias 0 in 20 % of the cases)."""
    v = {"link1.length": _log(rng, 1e-2, 1e3), "link2.length": _log(rng, 1e-2, 1e3),
         "link1.flexural_rigidity": _log(rng, 1.0, 1e12), "link2.flexural_rigidity": _log(rng, 1.0, 1e12),
         "payload.mass": _log(rng, 1e-4, 1e8), "payload.inertia": _log(rng, 1e-4, 1e10),
         "joints.locked_stiffness": tuple(_log(rng, 1.0, 1e12) for _ in range(3)),
         "link1.mass_per_length": _log(rng, 1e-2, 1e4), "link2.mass_per_length": _log(rng, 1e-2, 1e4),
         "end_effector.length": _log0(rng, 1e-3, 1e3), "payload.offset": _log0(rng, 1e-3, 1e3),
         "shuttle.offset": _log0(rng, 1e-3, 1e3),
         "shuttle.mass": _log(rng, 1.0, 1e9), "shuttle.inertia": _log(rng, 1.0, 1e11),
         "joints.unlocked_stiffness": tuple(_log(rng, 1e-6, 1.0) for _ in range(3)),
         "joints.gear_inertia": tuple(_log0(rng, 1e-2, 1e6) for _ in range(3))}
    v.update(_configuration(rng))
    return v


def realistic_case(rng) -> dict:
    """Every positive parameter of the shipped data set times 10^U(-1.5, 1.5); zero
    defaults and the unlocked (residual) stiffness kept; any angles, brakes and base."""
    arm = default_model()
    v = {}
    for name, val in arm.values.items():
        if name.startswith("configuration.") or name == "joints.unlocked_stiffness":
            continue
        f = lambda x: x * 10 ** rng.uniform(-1.5, 1.5) if x > 0 else x
        v[name] = tuple(float(f(x)) for x in val) if isinstance(val, tuple) else float(f(val))
    v.update(_configuration(rng))
    return v


def _scaled(arm, name, factor):
    v = arm.values[name]
    return arm.with_values({name: tuple(x * factor for x in v) if isinstance(v, tuple) else v * factor})


def _count_step_ok(arm, omega, k) -> bool:
    """Counts at w (1 -+ 1e-8), each on the coordinate variant with the largest sign
    margin of all of them (not the first acceptable one, as the solver takes)."""
    c = Counter(arm)
    for i, w in enumerate(omega):
        J = []
        for x in (w * (1 - DELTA), w * (1 + DELTA)):
            s, _ = max((c.inertia(key, x) for key in VARIANTS), key=lambda t: t[1])
            J.append(c.fm.clamped_count(x) + s)
        if not J[0] <= k + i < J[1]:
            return False
    return True


def check_case(values: dict, monotone: tuple | None = None, n_modes: int = N_MODES) -> dict:
    """Run one case and its checks.

    Parameters
    ----------
    values : dict
        Dotted parameter names -> values over the shipped data set.
    monotone : tuple of str or None
        Parameters to perturb for the monotonicity check (default: all of
        STIFFNESSES + MASSES).

    Returns
    -------
    dict
        ``flagged`` (bool: not certified, with ``warnings``), ``failed`` (names of the
        checks that failed), ``seconds`` (frequencies and modes), ``total_seconds`` (with
        the checks), ``error`` (a NumericalError text or None).
    """
    arm = default_model().with_values(values)
    t0 = time.monotonic()
    out = {"flagged": False, "failed": [], "warnings": [], "error": None}
    try:
        spec = frequencies(arm, n_modes)
        ms = compute_modes(arm, n_modes)
    except RuntimeError as e:  # NumericalError: a clear refusal counts as flagged
        out.update(flagged=True, error=str(e), seconds=time.monotonic() - t0)
        return out
    out["seconds"] = time.monotonic() - t0
    out["flagged"] = not (spec.count_checked and ms.count_checked)
    out["warnings"] = list(spec.warnings) + list(ms.warnings)
    failed = out["failed"]
    w = spec.omega
    if not np.allclose(ms.omega, w, rtol=1e-8, atol=0):
        failed.append("agree")
    if not _count_step_ok(arm, w, n_near_zero(arm)):
        failed.append("count")
    M, K = ms.generalized_matrices()
    if not np.max(np.abs(M - np.eye(len(w)))) <= 1e-8:
        failed.append("mass")
    with np.errstate(all="ignore"):
        rayleigh = np.max(np.abs(np.diag(K) / np.diag(M) / w**2 - 1))
    if not rayleigh <= 2e-8:
        failed.append("rayleigh")
    for name in (STIFFNESSES + MASSES if monotone is None else monotone):
        other = frequencies(_scaled(arm, name, 1.3), n_modes)
        if not other.count_checked:
            continue
        ok = np.all(other.omega >= w * (1 - 2e-8)) if name in STIFFNESSES else \
            np.all(other.omega <= w * (1 + 2e-8))
        if not ok:
            failed.append(f"monotone:{name}")
    if out["seconds"] > 30.0:
        failed.append("time")
    out["total_seconds"] = time.monotonic() - t0
    return out
