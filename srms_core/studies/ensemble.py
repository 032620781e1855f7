"""Ensembles of simulations: one slew simulated for many sampled parameter sets and
configurations ("how sure am I that this slew is quiet for this payload").

A member is one row of a :class:`~srms_core.studies.study_table.Study` (a configuration with
one draw of the parameters, :func:`srms_core.studies.study_sources.product_study`): its arm,
the driven joint's brake released, driven by its configuration's command profile (the slew,
shaped by the shaper designed for the nominal model when there is one), simulated from rest
to the end of the move plus a settling window (:func:`srms_core.sim.scenarios.run`).  Per
member: the peak payload deflection during the move, the residual vibration after it
(:func:`srms_core.sim.scenarios.residual_vibration`) and the driven joint's final angle.

:func:`simulate_chunk` is the pure function of one chunk (what a Dask worker runs,
:mod:`srms_core.studies.dask_chunks`); the run, its files and its report:
:mod:`srms_core.api.ensemble`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..model.arm import ArmModel
from ..reduced.profiles import Profile
from ..sim.scenarios import released, residual_vibration, run
from ..sim.simulator import Simulator
from ..sim.state import IntegrationError
from .study_table import Study

__all__ = ["SlewPlan", "MemberInput", "simulate_member", "simulate_chunk", "distribution", "RESULT_COLUMNS",
           "DEFAULT_CHUNK"]

#: Per-member result columns (after the study's input columns), in order
RESULT_COLUMNS = ("peak_deflection_m", "residual_rms_m", "residual_peak_m", "final_angle_deg", "move_end_s")
#: Members per chunk (per Dask task, per resume record): a member takes about a second
DEFAULT_CHUNK = 4


@dataclass(frozen=True)
class SlewPlan:
    """The input of every member of one configuration.

    Attributes
    ----------
    joint : int, 0..2
        The driven joint (its brake released).
    drive : 'velocity' or 'effort'
    profile : Profile
        Its command (a :class:`~srms_core.shaping.profile.ShapedProfile` when shaped).
    move_end : float [s]
        End of the (shaped) move: the peak deflection is taken up to it, the residual after it.
    settle : float > 0 [s]
        The residual-vibration window after ``move_end``: the run lasts ``move_end + settle``.
    """

    joint: int
    drive: str
    profile: Profile
    move_end: float
    settle: float


@dataclass(frozen=True)
class MemberInput:
    """What every member shares: the sample interval [s] (None: duration / 1000, at most
    0.5 s, as ``simulate``) and the :class:`~srms_core.sim.simulator.Simulator` options."""

    sample_dt: float | None
    sim_options: dict


def simulate_member(arm: ArmModel, plan: SlewPlan, shared: MemberInput) -> dict:
    """One member: {peak_deflection_m, residual_rms_m, residual_peak_m, final_angle_deg,
    move_end_s} of ``arm`` driven by ``plan`` (ValueError for bad options)."""
    duration = plan.move_end + plan.settle
    dt = shared.sample_dt if shared.sample_dt is not None else min(0.5, duration / 1000.0)
    sim = Simulator(released(arm, [plan.joint]), **shared.sim_options)
    sim.set_profile(plan.joint, plan.drive, plan.profile)
    ser = run(sim, duration, dt)
    d = np.linalg.norm(ser["tip_deflection"], axis=1)
    moving = ser.t <= plan.move_end + 1e-12
    res = residual_vibration(ser, plan.move_end)
    return {"peak_deflection_m": float(d[moving].max()), "residual_rms_m": res["rms_m"],
            "residual_peak_m": res["peak_m"], "final_angle_deg": float(np.degrees(ser["theta"][-1, plan.joint])),
            "move_end_s": float(plan.move_end)}


def simulate_chunk(base_values: dict, chunk: Study, plans: dict, shared: MemberInput, per_config: int,
                   offset: int) -> dict:
    """Validate and simulate the members of one chunk (a pure function: what a Dask worker runs).

    Parameters
    ----------
    base_values : dict
        ``ArmModel.values`` of every column a member does not give.
    chunk : Study
        Rows ``offset`` .. ``offset + len(chunk) - 1`` of the ensemble (configuration-major).
    plans : dict
        Configuration index -> :class:`SlewPlan`, or the error text of a configuration whose
        plan could not be made (its members get it).
    shared : MemberInput
    per_config : int
        Members per configuration (row r belongs to configuration r // per_config).
    offset : int

    Returns
    -------
    dict
        ``text`` (column -> normalised input text per row), ``values`` (m, 5) of
        :data:`RESULT_COLUMNS` (NaN for a bad member), ``ok`` (m,) bool, ``error`` (m,) str.
    """
    cases, good, errors, text = chunk.cases(ArmModel(base_values), offset)
    m = len(chunk)
    values = np.full((m, len(RESULT_COLUMNS)), np.nan)
    ok = np.zeros(m, dtype=bool)
    error = [""] * m
    for i, e in errors.items():
        error[i] = e
    for k, i in enumerate(good):
        plan = plans[(offset + i) // per_config]
        if isinstance(plan, str):
            error[i] = f"row {offset + i + 1}: {plan}"
            continue
        try:
            out = simulate_member(cases.arm(k), plan, shared)
        except (ValueError, IntegrationError, ArithmeticError, np.linalg.LinAlgError) as e:  # this member only
            error[i] = f"row {offset + i + 1}: {' '.join(str(e).split())}"
            continue
        values[i] = [out[c] for c in RESULT_COLUMNS]
        ok[i] = True
    return {"text": text, "values": values, "ok": ok, "error": error}


def distribution(x: np.ndarray, percentiles: Sequence[float]) -> dict | None:
    """Mean, standard deviation (ddof 1), min, max and percentiles (numpy's linear
    interpolation) of the finite values of ``x``; None when there are none."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if not len(x):
        return None
    return {"members": int(len(x)), "mean": float(x.mean()), "std": float(x.std(ddof=1)) if len(x) > 1 else None,
            "min": float(x.min()), "max": float(x.max()),
            "percentiles": {f"{p:g}": float(np.percentile(x, p)) for p in percentiles}}
