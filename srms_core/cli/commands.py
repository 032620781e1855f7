"""The CLI's command handlers: each takes the parsed options, calls the API layer
(:mod:`srms_core.api`; imported only after the inputs are read, so bad input is answered
before the solvers, numpy's and scipy's, are loaded) and returns the JSON-ready dict
(``--json``) or the text to print, or None when it wrote its own output.
"""
from __future__ import annotations

import json
import logging
import os
import sys
import time

from .. import api
from ..model.arm import ArmModel, load_params, parse_joints
from ..model.yaml_reader import check_output_path
from ..studies.study_sources import load_study
from ..studies.uncertainty import load_calibration

__all__ = ["arm_from_args", "MAX_DURATION", "progress_line", "WRITTEN", "check_written_paths",
           "read_inputs_first"] + [f"cmd_{c}" for c in (
    "frequencies", "modes", "table1", "lagrange", "simulate", "calibrate", "sweep", "ensemble", "report", "urdf",
    "shape")]

#: Longest simulated time the CLI accepts [s] (samples every 0.5 s are kept in memory).
MAX_DURATION = 1e5


#: The options naming a file each command writes (sweep's and ensemble's --output are resumed:
#: :func:`srms_core.api.sweep_output.lock_output`; report's is a folder)
WRITTEN = {"simulate": ("output", "figure"), "shape": ("output", "figure"), "calibrate": ("output",),
           "urdf": ("output",), "sweep": ("figure",), "ensemble": ("figure",)}


def check_written_paths(args) -> None:
    """Refuse, before any work, a written file's path that cannot take it (a folder, a FIFO
    without a reader, a missing folder: :func:`srms_core.model.yaml_reader.check_output_path`)."""
    for name in WRITTEN.get(args.command, ()):
        check_output_path(getattr(args, name, None), "--" + name)
    if args.command == "report" and args.output != "-" and os.path.lexists(args.output) \
            and not os.path.isdir(args.output):
        raise ValueError(f"--output {args.output}: not a folder (report writes reproduction.md and figures/ "
                         "into a folder)")


def read_inputs_first(args, options=("params", "study", "from_calibration")) -> None:
    """Read (and refuse) the input files of a command whose solvers are heavy before the
    API loads them (the simulator's numba kernels: 140 MB): ``--params``, ``--study`` and
    ``--from-calibration`` in full (the params file's info lines come once, from the command)."""
    if "params" in options and getattr(args, "params", None) is not None:
        quiet = logging.root.manager.disable
        logging.disable(logging.INFO)  # its info lines (stack keys) come once, from the command
        try:
            load_params(args.params)
        finally:
            logging.disable(quiet)
    if "study" in options and getattr(args, "study", None) is not None:
        load_study(args.study)
    if "from_calibration" in options and getattr(args, "from_calibration", None) is not None:
        try:
            load_calibration(args.from_calibration)
        except ValueError as e:  # as the command words it (srms_core.api.ensemble)
            raise ValueError(f"--from-calibration: {e}" if args.command == "ensemble" else str(e)) from None


def arm_from_args(args):
    """The ArmModel of --params with --joints, --base, --theta-deg applied."""
    arm = load_params(args.params)
    return arm.with_configuration(
        locked=parse_joints(args.joints) if args.joints is not None else None,
        base=args.base,
        theta_deg=args.theta_deg,
    )


def cmd_frequencies(args):
    arm = arm_from_args(args)  # bad input answered before the solver (scipy) is imported
    rep = api.frequencies_report(arm, args.modes, args.model)
    if args.json:
        return rep
    i = rep["inputs"]
    lines = [f"joints {i['joints']}, {i['base']} base, theta = {i['theta_deg']} deg, model {i['model']}",
             "near-zero modes [rad/s]: " + (", ".join(f"{w:.3e}" for w in rep["near_zero_rad_s"]) or "none")]
    lines += [f"omega_{k + 1:<3d} {w:14.8f} rad/s" for k, w in enumerate(rep["omega_rad_s"])]
    return "\n".join(lines + [f"warning: {w}" for w in rep["warnings"]])


def cmd_modes(args):
    arm = arm_from_args(args)
    rep = api.modes_report(arm, args.modes, args.model, args.samples, args.tolerance)
    if args.json:
        return rep
    paper = rep.get("paper_omega_rad_s")
    i = rep["inputs"]
    lines = [f"joints {i['joints']}, {i['base']} base, theta = {i['theta_deg']} deg",
             "shapes, omega, polynomial fits, orthogonality: full model (exact)"
             + ("; omega paper: the paper's determinant (Eqs. 1-25)" if paper is not None else ""),
             f"{'mode':>4} {'omega full [rad/s]':>19}" + (f" {'omega paper [rad/s]':>20}" if paper else "")
             + f" {'poly deg L1/L2':>15} {'max rel dev L1/L2':>22}"]
    for k, m in enumerate(rep["modes"]):
        p1, p2 = (lk["polynomial"] for lk in m["links"])
        lines.append(f"{m['index'] + 1:>4} {m['omega_rad_s']:19.8f}"
                     + (f" {paper[k]:20.8f}" if paper is not None and k < len(paper) else "")
                     + f" {p1['degree']:>7}/{p2['degree']:<7} "
                     f"{p1['max_relative_deviation']:10.2e}/{p2['max_relative_deviation']:.2e}")
    lines.append(f"orthogonality max |M_mn|/sqrt(M_mm M_nn) = {rep['orthogonality']:.2e}")
    return "\n".join(lines + [f"warning: {w}" for w in rep["warnings"]])


def cmd_table1(args):
    arm = load_params(args.params)
    rep = api.table1_report(args.model, arm)
    if args.json:
        return rep
    lines = [f"Table 1: fundamental frequency [rad/s], theta = (90, 0, 0) deg, model {args.model}",
             f"{'joints':<8}{'base':<7}{'model':>10}{'paper':>8}{'diff':>9}"]
    for r in rep["table1"]:
        lines.append(f"{r['joints']:<8}{r['base']:<7}{r['omega_rad_s']:10.4f}{r['paper_rad_s']:8.2f}"
                     f"{100 * r['relative_difference']:+8.1f}%")
    for name, key, title in (("table2", "theta2_deg", "Table 2: fixed base, 1-0-1, theta2 sweep"),
                             ("table3", "theta3_deg", "Table 3: fixed base, 1-1-0, theta3 sweep")):
        lines += ["", title, f"{'angle':>6}{'omega_det':>11}{'paper det':>11}{'paper Lag':>11}{'diff':>9}"]
        for r in rep[name]:
            lines.append(f"{r[key]:6.0f}{r['omega_det_rad_s']:11.4f}{r['paper_det_rad_s']:11.2f}"
                         f"{r['paper_lag_rad_s']:11.2f}{100 * r['relative_difference']:+8.1f}%")
    lines += ["", "Entries that no consistent model reproduces are explained in docs/reproduction.md."]
    return "\n".join(lines)


def cmd_lagrange(args):
    arm = load_params(args.params).with_configuration(
        locked=parse_joints(args.joints) if args.joints is not None else None, base=args.base)
    rep = api.lagrange_report(arm, modes_at_deg=tuple(args.modes_at_deg), theta_deg=args.theta_deg,
                          modes_per_link=args.modes_per_link)
    if args.json:
        return rep
    i = rep["inputs"]
    return "\n".join([f"Lagrange (Eq. 28), joints {i['joints']}, {i['base']} base, modes at {i['modes_at_deg']} deg, "
                      f"theta = {i['theta_deg']} deg, {i['modes_per_link']} mode(s) per link"]
                     + [f"omega_{k + 1:<3d} {w:14.8f} rad/s" for k, w in enumerate(rep["omega_rad_s"])]
                     + [f"warning: {w}" for w in rep["warnings"]])


def progress_line(total: float | None = None, unit: str = "", stream=None, clock=time.monotonic,
                  min_interval: float = 0.2):
    """A ``progress(fraction)`` callback drawing one line on ``stream`` (default stderr):
    bar, percent, rate (``unit``/s of ``total``, else %/s) and estimated time left,
    redrawn at most every ``min_interval`` s of ``clock`` (and at 100 %). None when the
    stream is not a terminal (no progress in logs, pipes, CI)."""
    stream = sys.stderr if stream is None else stream
    if not stream.isatty():
        return None
    start, last = clock(), [None]

    def show(fraction):
        fraction = min(max(float(fraction), 0.0), 1.0)
        now = clock()
        done = fraction >= 1.0
        if not done and last[0] is not None and now - last[0] < min_interval:
            return
        last[0] = now
        elapsed = now - start
        n = int(40 * fraction)
        line = f"\r[{'#' * n}{'.' * (40 - n)}] {100 * fraction:5.1f} %"
        if elapsed > 0 and fraction > 0:
            line += (f"  {total * fraction / elapsed:.3g} {unit}/s" if total else f"  {100 * fraction / elapsed:.3g} %/s")
            line += f"  {'done in' if done else 'ETA'} {_clock_time(elapsed if done else elapsed * (1 - fraction) / fraction)}"
        stream.write(f"{line:<79}" + ("\n" if done else ""))
        stream.flush()
    return show


def _clock_time(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def _progress_bar(args=None, total=None, unit=""):
    """The command's progress line on stderr; off with ``--quiet``."""
    return None if getattr(args, "quiet", False) else progress_line(total, unit)


def cmd_simulate(args):
    if not 0.0 < args.duration <= MAX_DURATION:  # also NaN
        raise ValueError(f"--duration must be a finite number in (0, {MAX_DURATION:g}] [s], got {args.duration:g}")
    if args.figure and not api.figures.available():  # before the run, not after it
        raise ValueError("--figure needs matplotlib: pip install 'srms_modal_ros[plots]'")
    arm = arm_from_args(args)  # bad input answered before the simulator (numba, scipy) is imported
    kw = {}
    for name in ("basis", "max_frequency", "modes_per_link", "damping_ratio", "high_mode_damping", "method",
                 "step", "rho_inf", "rtol", "atol", "max_step"):
        v = getattr(args, name)
        if v is not None:
            kw[name] = v
    if args.no_foreshortening:
        kw["foreshortening"] = False
    rep = api.simulate_report(arm, args.duration, bang_bang=args.bang_bang, rate=args.rate,
                          smooth_bang_bang=args.smooth_bang_bang, command_file=args.command_file,
                          initial_modal=args.initial_modal, initial_static_load=args.initial_static_load,
                          sample_dt=args.sample_dt, progress=_progress_bar(args, args.duration, "sim s"), keep_partial=True, shaper=args.shaper,
                          shaper_modes=args.shaper_modes, vibration_tolerance=args.vibration_tolerance, **kw)
    if args.output:
        _write_output(args.output, api.series_to_csv(rep) if args.output.endswith(".csv") else json.dumps(rep))
    if args.figure:
        api.figures.simulation_history(rep, args.figure)
    if rep["partial"]:  # interrupted: the series so far is written; exit 130 (srms_core.__main__)
        where = "stdout" if args.output == "-" else args.output
        raise KeyboardInterrupt(f"the series up to t = {rep['t'][-1]:g} s of {args.duration:g} s "
                                + (f"written to {where}, marked partial" if args.output else "not written (no --output)"))
    if args.json:
        return rep
    summary = rep.get("summary", {})
    where = "stdout" if args.output == "-" else args.output
    lines = [f"simulated {args.duration:g} s" + (f", written to {where}" if args.output else "")
             + (f", figure {args.figure}" if args.figure else "")]
    lines += [f"  {k}: {v}" for k, v in summary.items()]
    return "\n".join(lines + [f"warning: {w}" for w in rep["warnings"]])


def cmd_shape(args):
    arm = arm_from_args(args)
    read_inputs_first(args, ("from_calibration",))
    rep = api.shape_report(arm, args.joint, args.shaper, args.modes, drive=args.drive, rate=args.rate,
                           bang_bang=args.bang_bang, smooth_bang_bang=args.smooth_bang_bang,
                           from_calibration=args.from_calibration, vibration_tolerance=args.vibration_tolerance,
                           slew_deg=args.slew_deg, damping_ratio=args.damping_ratio)
    if args.output:
        drive, prof, t_end = api.shaped_profile(rep)
        _write_output(args.output, api.shaped_command_csv(prof, args.joint, drive, t_end))
    if args.figure:
        api.sensitivity_figure(rep, args.figure)
    if args.json:
        return rep
    i = rep["inputs"]
    lines = [f"joint {i['joint']} ({i['drive']} drive), joints {i['joints']}, {i['base']} base, theta = "
             f"{i['theta_deg']} deg, shaper {i['shaper']}, slew {i['slew_deg']:.3g} deg"
             + (f", frequency spread {rep['frequency_spread']['spread']:.3g}" if rep["frequency_spread"] else ""),
             f"{'mode':>4} {'omega [rad/s]':>14} {'zeta':>7} {'share':>9} {'band [rad/s]':>20} {'kind':>5}"]
    for m in rep["modes_shaped"]:
        lo, hi = m["band_rad_s"]
        lines.append(f"{m['index'] + 1:>4} {m['omega_rad_s']:14.6f} {m['zeta']:7.4f} {m['share']:9.2e} "
                     f"{lo:9.4f}-{hi:<10.4f} {m['kind']:>5}")
    lines.append(f"impulses ({len(rep['impulses']['times_s'])}): " + ", ".join(
        f"{a:.4f}@{t:.4g}s" for t, a in zip(rep["impulses"]["times_s"], rep["impulses"]["amplitudes"])))
    lines.append(f"added move time {rep['added_time_s']:.4g} s (lowest shaped damped period "
                 f"{rep['lowest_shaped_period_s']:.4g} s; {rep['combination']} of the modes, the convolution "
                 f"{rep['convolution_time_s']:.4g} s)")
    v = rep["verification"]
    lines.append("verified by simulation: " + (", ".join(f"{c['label']} (+{c['added_time_s']:.4g} s) ratio "
                                                        f"{c['ratio']:.4f}" for c in v["checked"])
                                                + f" -> {v['chosen']}" if v["checked"] else f"no ({v['reason']})"))
    if args.output and args.output != "-":
        lines.append(f"shaped profile written to {args.output}")
    return "\n".join(lines + [f"warning: {w}" for w in rep["warnings"]])


def cmd_calibrate(args):
    to_stdout = args.output == "-"
    rep = api.run_calibration(args.params, args.measured, args.fit, args.model, None if to_stdout else args.output)
    if to_stdout:
        _write_output("-", ArmModel.from_dict(rep["params"]).to_yaml())
    return rep if args.json else api.calibration_text(rep)


def cmd_sweep(args):
    """Ctrl-C exits with 130 and one line: the rows written so far stay, and the same command
    continues after them. Exit status 3 (``api.sweep.EXIT_BAD_ROWS``) when some rows failed."""
    if args.output == "-":  # as every command's --output -: stdout
        args.output = None
    propagate = args.samples is not None or args.from_calibration is not None
    read_inputs_first(args, ("from_calibration",))
    try:
        return (api.uncertainty_cli if propagate else api.sweep_cli)(args, _progress_bar(args))
    except KeyboardInterrupt:
        raise KeyboardInterrupt("run the same command again to continue after the last complete row") from None


def cmd_ensemble(args):
    """Ctrl-C exits with 130 and one line: the members written so far stay, and the same command
    continues after them. Exit status 3 when some members failed."""
    read_inputs_first(args)
    if args.output is not None:  # the output and its record, before the simulator loads
        api.check_resumable(args.output, args.restart)
    try:
        return api.ensemble_cli(args, _progress_bar(args))
    except KeyboardInterrupt:
        raise KeyboardInterrupt("run the same command again to continue after the last complete member"
                                if args.output else "no --output: nothing kept") from None


def cmd_report(args):
    if args.output == "-":
        raise ValueError("report --output must be a folder (it writes reproduction.md and figures/), got '-'")
    arm = load_params(args.params)  # bad input answered before the report's solvers and simulator load
    path = api.write_report(args.output, arm, progress=_progress_bar(args))
    if not api.figures.available():
        print("srms report: warning: matplotlib is not installed: figures skipped, reproduction.md written "
              "without them (install the 'plots' extra: pip install matplotlib)", file=sys.stderr)
    return f"wrote {path}"


def cmd_urdf(args):
    arm = load_params(args.params)  # bad input answered before the URDF's imports
    _write_output(args.output, api.arm_urdf(arm, args.joint_names, args.base_link,
                                            ros2_control=args.ros2_control, command_interface=args.command_interface))
    return None if args.output == "-" else f"wrote {args.output}"


def _write_output(path: str, text: str) -> None:
    """The text of an output file: to ``path``, or to stdout for ``-``."""
    if path == "-":
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
        sys.stdout.flush()
        return
    with open(path, "w") as f:
        f.write(text)
