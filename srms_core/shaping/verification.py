"""``auto`` verified by simulation: the candidate shapers of a planned move run on the simulator.

The linearised choice of :func:`srms_core.shaping.design.design_shaper` (the shortest design whose
R stays <= target over the path band) misses what the nonlinear dynamics add on large slews (the
free-base wrist torque slew of 16 deg: predicted <= 3.6 %, simulated 14 %; docs/shaping.md).  Given
the base profile, :func:`verify_candidates` runs the move on the project's simulator (the same arm,
drive and settings as the run): unshaped once (extended as later candidates need), then each
candidate shaped, in order of added time, and keeps the first whose simulated residual ratio is
<= target.  If none passes, the lowest ratio, with a warning.

Residual (as test/test_shaping.py and docs/shaping.md define it): the RMS of the payload deflection
|tip_deflection| over [t_move + added, + WINDOW_PERIODS damped periods of the lowest shaped mode],
the same window for the unshaped and the shaped run, samples every SAMPLE_DT on the run's grid.
Each shaped run ends at its window's end (move end + window).
"""
from __future__ import annotations

import math

import numpy as np

from ..model.validation import number
from ..sim.scenarios import released, run
from ..sim.settings import SimulatorSettings
from ..sim.simulator import Simulator
from .profile import ShapedProfile

__all__ = ["verify_candidates", "residual_window", "window_rms", "SAMPLE_DT", "WINDOW_PERIODS", "UNVERIFIED"]

#: Sample interval [s] of the verification runs (test/test_shaping.py's).
SAMPLE_DT = 0.25
#: Length of the residual window in damped periods of the lowest shaped mode.
WINDOW_PERIODS = 2.0
#: Why a design without a base profile is not verified (the ROS node, ``shape --drive``).
UNVERIFIED = ("no base profile: the choice is the linearised prediction (R <= target over the path band), "
              "not simulated")


def residual_window(t_move: float, design) -> tuple[float, float]:
    """(start [s], length [s]) of the residual window of ``design`` after a move ending at ``t_move``."""
    return t_move + design.added_time, WINDOW_PERIODS * design.lowest_period


def window_rms(t, deflection, t0: float, window: float) -> float:
    """RMS [m] of |deflection| (n, 3) [m] over the samples t (n,) [s] in [t0, t0 + window]."""
    d = np.linalg.norm(deflection, axis=1)
    sel = (t >= t0 - 1e-9) & (t <= t0 + window + 1e-9)
    if not sel.any():
        raise ValueError(f"residual window [{t0:g}, {t0 + window:g}] s holds no sample")
    return float(np.sqrt(np.mean(d[sel] ** 2)))


def _grid_end(t: float) -> float:
    """``t`` rounded up to the sample grid (so an extended run keeps the grid)."""
    return SAMPLE_DT * math.ceil(t / SAMPLE_DT - 1e-9)


class _Unshaped:
    """The unshaped move, simulated once and extended on demand."""

    def __init__(self, arm, joint, drive, profile, settings):
        self.sim = Simulator(arm, settings=settings)
        self.sim.set_profile(joint, drive, profile)
        self.t, self.d = np.zeros(0), np.zeros((0, 3))

    def rms(self, t0, window):
        end = _grid_end(t0 + window)
        if end > self.sim.time + 1e-9:
            ser = run(self.sim, end - self.sim.time, SAMPLE_DT)
            first = 1 if self.t.size else 0          # the start sample is the previous run's last
            self.t = np.concatenate([self.t, ser.t[first:]])
            self.d = np.concatenate([self.d, ser["tip_deflection"][first:]])
        return window_rms(self.t, self.d, t0, window)


def verify_candidates(arm, joint: int, drive: str, profile, t_move: float, candidates, target: float,
                      settings: SimulatorSettings | None = None):
    """(index of the chosen candidate, verification dict) of ``candidates`` [(label, ShaperDesign)]
    for the move ``profile`` of joint ``joint`` (0..2) under ``drive`` ending at ``t_move`` [s].

    The candidates are simulated in order of added time until one's residual ratio is <= ``target``
    (that one is chosen); if none is, the lowest ratio is chosen and ``warning`` says so.  The dict:
    verified (bool), target, window_periods, sample_dt_s, checked [{label, added_time_s, unshaped_rms_m,
    shaped_rms_m, ratio}], chosen (label), warning (str or None)."""
    t_move = number("t_move", t_move, 0.0, 1e7, low_open=True, unit="s")
    target = number("target residual", target, 0.0, 1.0, low_open=True, high_open=True, unit="1")
    if not candidates:
        raise ValueError("verify_candidates needs at least one candidate design")
    settings = SimulatorSettings() if settings is None else settings
    arm = released(arm, [joint])
    order = sorted(range(len(candidates)), key=lambda i: candidates[i][1].added_time)
    unshaped = _Unshaped(arm, joint, drive, profile, settings)
    checked, chosen = [], None
    for i in order:
        label, d = candidates[i]
        t0, window = residual_window(t_move, d)
        sim = Simulator(arm, settings=settings)
        sim.set_profile(joint, drive, ShapedProfile(profile, d.shaper))
        ser = run(sim, _grid_end(t0 + window), SAMPLE_DT)
        shaped = window_rms(ser.t, ser["tip_deflection"], t0, window)
        un = unshaped.rms(t0, window)
        ratio = shaped / un if un > 0.0 else math.inf
        checked.append({"label": label, "added_time_s": d.added_time, "unshaped_rms_m": un,
                        "shaped_rms_m": shaped, "ratio": ratio})
        if ratio <= target:
            chosen = i
            break
    warning = None
    if chosen is None:
        k = min(range(len(checked)), key=lambda k: checked[k]["ratio"])
        best, chosen = checked[k], order[k]
        ratios = ", ".join("{} {:.3g}".format(c["label"], c["ratio"]) for c in checked)
        warning = (f"auto shaper: no candidate keeps the simulated residual ratio <= {target:g} ({ratios}); "
                   f"the lowest, {best['label']}, is used")
    return chosen, {"verified": warning is None, "target": target, "window_periods": WINDOW_PERIODS,
                    "sample_dt_s": SAMPLE_DT, "checked": checked, "chosen": candidates[chosen][0],
                    "warning": warning}
