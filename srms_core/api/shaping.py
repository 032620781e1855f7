"""The input-shaping report (``srms shape``, schema ``srms.shape/1``, msg_docs/json.md) and the
shaper of ``srms simulate --shaper``.

:func:`shape_report` designs the shaper of one released joint's drive
(:func:`srms_core.shaping.design.design_shaper`) and returns the impulses, the modes shaped with
their participation, the added move time and the predicted residual-vibration sensitivity
curve V(omega (1 + e)) of each shaped mode against the relative frequency error e;
:func:`shaped_command_csv` writes a shaped profile in the ``--command-file`` format;
:func:`calibration_spread` turns a calibration report into the relative frequency spread of the
shaped modes (draws of the fitted parameters, as ``sweep --samples --from-calibration``).
"""
from __future__ import annotations

import numpy as np

from ..model.arm import ArmModel
from ..model.validation import choice, integer
from ..reduced.profiles import SmoothBangBang, StepBangBang, Table
from ..shaping.design import KINDS, MAX_SPREAD, PARTICIPATION_TOL, design_shaper, planned_slew_deg, verified_design
from ..shaping.participation import SHAPED_DRIVES, mode_participation
from ..shaping.profile import ShapedProfile, sample_profile
from ..shaping.shapers import DEFAULT_VIBRATION_TOLERANCE, Shaper, check_vibration_tolerance
from ..sim.scenarios import JOINT_NAMES
from ..studies.study_table import column_spec
from ..studies.uncertainty import load_calibration
from .plotting import available, pyplot
from .simulation import parse_bang_bang, parse_rate

__all__ = ["shape_report", "shaped_profile", "shaped_command_csv", "calibration_spread", "base_profile",
           "sensitivity_figure", "SPREAD_DRAWS", "SPREAD_PERCENTILE"]

SCHEMA = "srms.shape/1"
#: Draws of the fitted parameters for the frequency spread (each a reduced-model eigenproblem
#: of about 0.2 s: the spread's 97.5th percentile of 24 draws is within ~30 % of its limit).
SPREAD_DRAWS = 24
#: The spread of a mode: this percentile of |omega_draw / omega_nominal - 1| over the draws.
SPREAD_PERCENTILE = 97.5
#: Relative frequency errors of the sensitivity curve.
SENSITIVITY_ERRORS = np.linspace(-0.5, 0.5, 101)


def base_profile(joint: int, rate=None, bang_bang=None, smooth_bang_bang=None):
    """(drive, Profile, end of the move [s]) of one CLI slew argument for joint ``joint`` (1..3), or
    (None, None, None) if none is given; ValueError if more than one is, or for another joint."""
    given = [(n, v) for n, v in (("rate", rate), ("bang_bang", bang_bang), ("smooth_bang_bang", smooth_bang_bang))
             if v is not None]
    if not given:
        return None, None, None
    if len(given) > 1:
        raise ValueError(f"give one base profile for the shaper, got {', '.join(n for n, _ in given)}")
    name, value = given[0]
    if name == "rate":
        jj, w, ts, tb = parse_rate(value)
        if tb is not None:
            raise ValueError("rate: a shaped rate slew takes no T_BRAKE_S (the brake would cut the shaped command)")
        out = ("velocity", Table([0.0, ts, ts], [w, w, 0.0]), ts)
    else:
        jj, tq, th = parse_bang_bang(value, name)
        out = ("effort", (StepBangBang if name == "bang_bang" else SmoothBangBang)(tq, th), 2.0 * th)
    if jj != joint:
        raise ValueError(f"{name}: JOINT {jj} is not the shaped joint --joint {joint}")
    return out


def calibration_spread(path, arm: ArmModel, joint: int, drive: str, modes: int, *, draws: int = SPREAD_DRAWS,
                       seed: int = 0, damping_ratio: float = 0.0) -> tuple[ArmModel, float, dict]:
    """(the fitted arm in ``arm``'s configuration, relative spread, details) of a calibration report:
    ``draws`` draws of the fitted parameters, the first ``modes`` vibration modes of the joint's
    drive in each, the spread the largest over those modes of the SPREAD_PERCENTILE-th percentile of
    |omega / nominal - 1|."""
    dist = load_calibration(path)
    draws = integer("spread draws", draws, 2, 10_000)
    fitted = dist.arm.with_configuration(locked=arm.locked, base=arm.base, theta_deg=arm.theta_deg)
    nominal = np.array([m.omega for m in mode_participation(fitted, joint, drive, damping_ratio=damping_ratio)[:modes]])
    cols, _ = dist.sample(draws, np.random.default_rng(seed))
    rel = np.full((draws, len(nominal)), np.nan)
    for i in range(draws):
        changes = {}
        for c, v in cols.items():
            name, idx = column_spec(c)
            if idx is None:
                changes[name] = float(v[i])
            else:
                vec = list(changes.get(name, fitted.values[name]))
                vec[idx] = float(v[i])
                changes[name] = tuple(vec)
        w = [m.omega for m in mode_participation(fitted.with_values(changes), joint, drive,
                                                 damping_ratio=damping_ratio)[:len(nominal)]]
        rel[i, :len(w)] = np.array(w) / nominal[:len(w)] - 1.0
    per_mode = np.nanpercentile(np.abs(rel), SPREAD_PERCENTILE, axis=0)
    spread = float(min(np.max(per_mode), MAX_SPREAD))
    return fitted, spread, {"calibration": str(path), "draws": draws, "seed": seed, "percentile": SPREAD_PERCENTILE,
                            "relative_spread_per_mode": [float(x) for x in per_mode], "spread": spread,
                            "fitted": list(dist.names)}


def shape_report(arm: ArmModel, joint: int, shaper: str = "auto", modes: int = 3, *, drive: str | None = None,
                 rate=None, bang_bang=None, smooth_bang_bang=None, from_calibration=None,
                 vibration_tolerance: float = DEFAULT_VIBRATION_TOLERANCE, slew_deg: float | None = None,
                 damping_ratio: float = 0.0) -> dict:
    """The shaper of joint ``joint`` (1..3) as a JSON-ready dict (schema ``srms.shape/1``).

    ``drive`` ('velocity' default, 'effort', 'position') or a base profile (``rate``,
    ``bang_bang``, ``smooth_bang_bang``, the simulate syntax), whose planned motion sets the
    path band (``slew_deg`` overrides it); ``from_calibration``: a calibration report whose
    spread widens the band (and whose fitted parameters replace ``arm``'s)."""
    j1 = integer("--joint", joint, 1, 3)
    choice("--shaper", shaper, KINDS)
    n_modes = integer("--modes", modes, 1, 40)
    vibration_tolerance = check_vibration_tolerance(vibration_tolerance, "--vibration-tolerance")
    pdrive, prof, t_move = base_profile(j1, rate, bang_bang, smooth_bang_bang)
    if drive is not None:
        choice("--drive", drive, SHAPED_DRIVES)
        if pdrive is not None and drive != pdrive:
            raise ValueError(f"--drive {drive} differs from the base profile's drive {pdrive}")
    drive = pdrive or drive or "velocity"
    j = j1 - 1
    if arm.locked[j]:
        raise ValueError(f"--joint {j1} is locked in --joints {arm.joints_label}: a shaper drives a released joint")
    spread, spread_doc = 0.0, None
    if from_calibration is not None:
        arm, spread, spread_doc = calibration_spread(from_calibration, arm, j, drive, n_modes,
                                                     damping_ratio=damping_ratio)
    if slew_deg is None:
        slew_deg = planned_slew_deg(arm, j, drive, prof, t_move) if prof is not None else 0.0
    kw = dict(vibration_tolerance=vibration_tolerance, spread=spread, slew_deg=slew_deg, damping_ratio=damping_ratio)
    if shaper == "auto" and prof is not None:   # verified on the simulator (default settings, this damping)
        d = verified_design(arm, j, drive, prof, t_move, n_modes, **kw)
    else:
        d = design_shaper(arm, j, shaper, drive, n_modes, **kw)
        if prof is not None:
            d.verification = {"verified": False, "checked": [],
                              "reason": f"shaper {shaper!r} as requested: only 'auto' is verified by simulation"}
    sens = []
    for m in d.modes:
        w = m["omega_rad_s"] * (1.0 + SENSITIVITY_ERRORS)
        sens.append({"mode": m["index"] + 1, "omega_rad_s": m["omega_rad_s"],
                     "residual": [float(v) for v in d.shaper.relative_residual(w, m["zeta"])]})
    out = {
        "schema": SCHEMA,
        "inputs": {"joints": arm.joints_label, "base": arm.base, "theta_deg": list(arm.theta_deg), "joint": j1,
                   "drive": drive, "shaper": shaper, "modes": n_modes, "vibration_tolerance": d.vibration_tolerance,
                   "damping_ratio": damping_ratio, "slew_deg": float(slew_deg), "from_calibration":
                   None if from_calibration is None else str(from_calibration),
                   "rate": rate, "bang_bang": bang_bang, "smooth_bang_bang": smooth_bang_bang},
        "impulses": {"times_s": [float(t) for t in d.shaper.times],
                     "amplitudes": [float(a) for a in d.shaper.amplitudes]},
        "modes_shaped": d.modes,
        "participation": d.participation,
        "participation_tolerance": PARTICIPATION_TOL,
        "added_time_s": d.added_time,
        "lowest_shaped_period_s": d.lowest_period,
        "combination": d.combination,
        "convolution_time_s": d.convolution_time,
        "frequency_spread": spread_doc,
        "sensitivity": {"relative_frequency_error": [float(e) for e in SENSITIVITY_ERRORS], "modes": sens},
        "verification": d.verification,
        "warnings": list(d.warnings),
    }
    if prof is not None:
        out["move_time_s"] = {"unshaped": float(t_move), "shaped": float(t_move + d.added_time)}
    return out


def shaped_profile(report: dict):
    """(drive, ShapedProfile, end of the shaped move [s]) of a :func:`shape_report` with a base profile."""
    i = report["inputs"]
    drive, prof, t_move = base_profile(i["joint"], i["rate"], i["bang_bang"], i["smooth_bang_bang"])
    if prof is None:
        raise ValueError("--output needs a base profile to shape: --rate, --bang-bang or --smooth-bang-bang")
    imp = report["impulses"]
    shaper = Shaper(np.array(imp["times_s"]), np.array(imp["amplitudes"]))
    return drive, ShapedProfile(prof, shaper), t_move + shaper.duration


def shaped_command_csv(profile, joint: int, drive: str, t_end: float, dt: float | None = None) -> str:
    """The shaped ``profile`` of joint ``joint`` (1..3) as a command file (``t,<joint>.<drive>``,
    :func:`srms_core.reduced.profiles.read_command_file`): linear between rows, sampled every
    ``dt`` [s] (default t_end / 2000) and at every break, jumps as repeated times."""
    dt = t_end / 2000.0 if dt is None else dt
    t, v = sample_profile(profile, t_end, dt)
    lines = [f"t,{JOINT_NAMES[joint - 1]}.{drive}"] + [f"{a:.12g},{b:.12g}" for a, b in zip(t, v)]
    return "\n".join(lines) + "\n"


def sensitivity_figure(report: dict, path) -> None:
    """PNG of the report's sensitivity curves (residual V against the relative frequency error)."""
    if not available():
        raise ValueError("--figure needs matplotlib: pip install 'srms_modal_ros[plots]'")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.0))
    e = 100.0 * np.array(report["sensitivity"]["relative_frequency_error"])
    for s in report["sensitivity"]["modes"]:
        ax.plot(e, 100.0 * np.array(s["residual"]), label=f"mode {s['mode']} ({s['omega_rad_s']:.4g} rad/s)")
    ax.axhline(100.0 * report["inputs"]["vibration_tolerance"], color="k", lw=0.8, ls="--", label="V tolerance")
    ax.set_xlabel("frequency error [%]")
    ax.set_ylabel("residual vibration [% of unshaped]")
    i = report["inputs"]
    ax.set_title(f"{i['shaper']} shaper, joint {i['joint']} ({i['drive']}), {i['joints']} {i['base']}, "
                 f"+{report['added_time_s']:.3g} s", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
