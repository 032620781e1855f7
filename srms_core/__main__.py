"""Command line: ``python -m srms_core SUBCOMMAND ...`` (also the ``srms`` script).

Subcommands print text, or with ``--json`` the documented JSON (msg_docs/json.md).
Bad input exits with code 2 and one line naming the parameter; so does any other
failure (no traceback on any path). ``--output -`` writes the output file to stdout
(the usual printout then goes to stderr). A closed reader (``srms ... | head``) ends
the program quietly with status 141, as for other tools.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

from numpy.linalg import LinAlgError

from .params import load_params, parse_joints, BASES
from .urdf import DEFAULT_BASE_LINK as URDF_BASE, DEFAULT_JOINT_NAMES as URDF_JOINTS

MODELS = ("full", "paper")
#: Longest simulated time the CLI accepts [s] (samples every 0.5 s are kept in memory).
MAX_DURATION = 1e5
PARAMS_HELP = "ROS 2 parameter file (/**: ros__parameters:, or a stack file with srms_sim:/srms_modal: " \
              "sections; msg_docs/parameters.md) (default: the shipped data set srms_core/data/default.yaml)"


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line (``srms SUB: error: ...``) and exit code 2."""

    def error(self, message):
        print(f"{self.prog}: error: {message.splitlines()[0] if message else 'bad usage'}"
              f" (see {self.prog.split()[0]} -h)", file=sys.stderr)
        raise SystemExit(2)


def _add_model_options(p: argparse.ArgumentParser, modes_default: int | None = 5) -> None:
    p.add_argument("--params", metavar="FILE", help=PARAMS_HELP)
    p.add_argument("--joints", metavar="J1-J2-J3", help="brakes in paper notation, 1 = locked, joint 1 first "
                   "(e.g. 1-0-1) (default: the params file's configuration.locked)")
    p.add_argument("--base", choices=BASES, help="fixed or free-floating Shuttle "
                   "(default: the params file's configuration.base)")
    p.add_argument("--theta-deg", nargs=3, type=float, metavar=("T1", "T2", "T3"),
                   help="joint angles of joints 1-3 [deg] (default: the params file's configuration.theta_deg)")
    p.add_argument("--model", choices=MODELS, default="full",
                   help="full (exact) or paper (the paper's determinant) formulation (default: %(default)s)")
    if modes_default is not None:
        p.add_argument("--modes", type=int, default=modes_default, metavar="N",
                       help="number of flexible modes (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print JSON (msg_docs/json.md) (default: text)")


def arm_from_args(args):
    """The ArmModel of --params with --joints, --base, --theta-deg applied."""
    arm = load_params(args.params)
    return arm.with_configuration(
        locked=parse_joints(args.joints) if args.joints is not None else None,
        base=args.base,
        theta_deg=args.theta_deg,
    )


def _cmd_frequencies(args):
    arm = arm_from_args(args)  # bad input answered before the solver (scipy) is imported
    from . import api
    rep = api.frequencies_report(arm, args.modes, args.model)
    if args.json:
        return rep
    i = rep["inputs"]
    lines = [f"joints {i['joints']}, {i['base']} base, theta = {i['theta_deg']} deg, model {i['model']}",
             "near-zero modes [rad/s]: " + (", ".join(f"{w:.3e}" for w in rep["near_zero_rad_s"]) or "none")]
    lines += [f"omega_{k + 1:<3d} {w:14.8f} rad/s" for k, w in enumerate(rep["omega_rad_s"])]
    return "\n".join(lines + [f"warning: {w}" for w in rep["warnings"]])


def _cmd_modes(args):
    arm = arm_from_args(args)
    from . import api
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


def _cmd_table1(args):
    arm = load_params(args.params)
    from . import api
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


def _cmd_lagrange(args):
    from .api import lagrange_report
    arm = load_params(args.params).with_configuration(
        locked=parse_joints(args.joints) if args.joints is not None else None, base=args.base)
    rep = lagrange_report(arm, modes_at_deg=tuple(args.modes_at_deg), theta_deg=args.theta_deg,
                          modes_per_link=args.modes_per_link)
    if args.json:
        return rep
    i = rep["inputs"]
    return "\n".join([f"Lagrange (Eq. 28), joints {i['joints']}, {i['base']} base, modes at {i['modes_at_deg']} deg, "
                      f"theta = {i['theta_deg']} deg, {i['modes_per_link']} mode(s) per link"]
                     + [f"omega_{k + 1:<3d} {w:14.8f} rad/s" for k, w in enumerate(rep["omega_rad_s"])]
                     + [f"warning: {w}" for w in rep["warnings"]])


def _progress_bar():
    def show(fraction):
        n = int(40 * fraction)
        sys.stderr.write(f"\r[{'#' * n}{'.' * (40 - n)}] {100 * fraction:5.1f} %")
        if fraction >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show if sys.stderr.isatty() else None


def _cmd_simulate(args):
    if not 0.0 < args.duration <= MAX_DURATION:  # also NaN
        raise ValueError(f"--duration must be a finite number in (0, {MAX_DURATION:g}] [s], got {args.duration:g}")
    arm = arm_from_args(args)  # bad input answered before the simulator (numba, scipy) is imported
    from .simulate import simulate_report, series_to_csv
    kw = {}
    for name in ("basis", "max_frequency", "modes_per_link", "damping_ratio", "high_mode_damping", "method",
                 "step", "rho_inf", "rtol", "atol", "max_step"):
        v = getattr(args, name)
        if v is not None:
            kw[name] = v
    if args.no_foreshortening:
        kw["foreshortening"] = False
    rep = simulate_report(arm, args.duration, bang_bang=args.bang_bang, rate=args.rate,
                          smooth_bang_bang=args.smooth_bang_bang, command_file=args.command_file,
                          initial_modal=args.initial_modal, initial_static_load=args.initial_static_load,
                          sample_dt=args.sample_dt, progress=_progress_bar(), **kw)
    if args.output:
        _write_output(args.output, series_to_csv(rep) if args.output.endswith(".csv") else json.dumps(rep))
    if args.json:
        return rep
    summary = rep.get("summary", {})
    where = "stdout" if args.output == "-" else args.output
    lines = [f"simulated {args.duration:g} s" + (f", written to {where}" if args.output else "")]
    lines += [f"  {k}: {v}" for k, v in summary.items()]
    return "\n".join(lines + [f"warning: {w}" for w in rep["warnings"]])


def _cmd_calibrate(args):
    from .api.calibration import run_calibration, calibration_text
    to_stdout = args.output == "-"
    rep = run_calibration(args.params, args.measured, args.fit, args.model, None if to_stdout else args.output)
    if to_stdout:
        from .params import ArmModel
        _write_output("-", ArmModel.from_dict(rep["params"]).to_yaml())
    return rep if args.json else calibration_text(rep)


def _cmd_sweep(args):
    from .sweep import cli
    return cli(args, _progress_bar())


def _cmd_report(args):
    from . import figures
    from .report import write_report
    if args.output == "-":
        raise ValueError("report --output must be a folder (it writes reproduction.md and figures/), got '-'")
    path = write_report(args.output, load_params(args.params))
    if not figures.available():
        print("srms report: warning: matplotlib is not installed: figures skipped, reproduction.md written "
              "without them (install the 'plots' extra: pip install matplotlib)", file=sys.stderr)
    return f"wrote {path}"


def _cmd_urdf(args):
    from .urdf import arm_urdf
    _write_output(args.output, arm_urdf(load_params(args.params), args.joint_names, args.base_link))
    return None if args.output == "-" else f"wrote {args.output}"


def _write_output(path: str, text: str) -> None:
    """The text of an output file: to ``path``, or to stdout for ``-``."""
    if path == "-":
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
        sys.stdout.flush()
        return
    with open(path, "w") as f:
        f.write(text)


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="srms", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("frequencies", help="natural frequencies of one configuration")
    _add_model_options(p)
    p.set_defaults(func=_cmd_frequencies)
    p = sub.add_parser("modes", help="mode shapes, polynomial fits, generalised mass")
    _add_model_options(p, modes_default=3)
    p.add_argument("--samples", type=int, default=21, help="points per link in the sampled shapes (default: %(default)s)")
    p.add_argument("--tolerance", type=float, default=1e-3,
                   help="max relative deviation of the polynomial fit (default: %(default)s)")
    p.set_defaults(func=_cmd_modes)
    p = sub.add_parser("table1", help="the paper's Tables 1-3 beside the model")
    p.add_argument("--params", metavar="FILE", help=PARAMS_HELP + "; the configurations are the paper's")
    p.add_argument("--model", choices=MODELS, default="full",
                   help="full (exact) or paper (the paper's determinant) formulation (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print JSON (msg_docs/json.md) (default: text)")
    p.set_defaults(func=_cmd_table1)
    p = sub.add_parser("lagrange", help="frequencies of the linearised reduced model (Eq. 28)")
    p.add_argument("--params", metavar="FILE", help=PARAMS_HELP)
    p.add_argument("--joints", metavar="J1-J2-J3", help="brakes in paper notation, 1 = locked, joint 1 first "
                   "(default: the params file's configuration.locked)")
    p.add_argument("--base", choices=BASES, help="fixed or free-floating Shuttle "
                   "(default: the params file's configuration.base)")
    p.add_argument("--modes-at-deg", nargs=3, type=float, default=(90.0, 0.0, 0.0), metavar=("T1", "T2", "T3"),
                   help="configuration where the mode set is computed [deg] (default: 90 0 0)")
    p.add_argument("--theta-deg", nargs=3, type=float, metavar=("T1", "T2", "T3"),
                   help="configuration of the linearisation [deg] (default: the params file's configuration.theta_deg)")
    p.add_argument("--modes-per-link", type=int, default=1,
                   help="assumed modes per link in the reduced model (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print JSON (msg_docs/json.md) (default: text)")
    p.set_defaults(func=_cmd_lagrange)
    p = sub.add_parser("simulate", help="time simulation of the reduced flexible dynamics")
    _add_model_options(p, modes_default=None)
    p.add_argument("--duration", type=float, required=True, metavar="S", help="simulated time [s]")
    p.add_argument("--bang-bang", metavar="JOINT:TORQUE_NM:T_HALF_S",
                   help="JOINT (1-3) torque +T for T_HALF_S, then -T for T_HALF_S (joint brake released) "
                        "(default: none)")
    p.add_argument("--smooth-bang-bang", metavar="JOINT:TMAX_NM:T_HALF_S",
                   help="JOINT (1-3) torque TMAX/2 (1 - cos(2 pi t/T_HALF_S)) for T_HALF_S, then its negative "
                        "(brake released) (default: none)")
    p.add_argument("--rate", metavar="JOINT:RAD_S:T_S[:T_BRAKE_S]",
                   help="JOINT (1-3) rate command for T_S, then 0 (brake on again at T_BRAKE_S) (default: none)")
    p.add_argument("--command-file", metavar="FILE.csv",
                   help="time-varying commands: a t column and <joint>.<effort|velocity|position> columns, "
                        "linear between rows (msg_docs/json.md) (default: none)")
    p.add_argument("--initial-modal", nargs="+", type=float, metavar="Q",
                   help="initial elastic coordinates (default: at rest)")
    p.add_argument("--initial-static-load", nargs=2, type=float, metavar=("FX", "FY"),
                   help="start from the static deflection under this force at the payload centre "
                        "[N, Shuttle frame], all joints locked (default: undeformed)")
    p.add_argument("--sample-dt", type=float, metavar="S", help="output interval [s] (default: duration/1000, <= 0.5)")
    p.add_argument("--basis", choices=("craig-bampton", "modes", "clamped-free"),
                   help="link shapes (default: craig-bampton)")
    p.add_argument("--modes-per-link", type=int,
                   help="shapes per link of the modes/clamped-free bases (default: 1)")
    p.add_argument("--max-frequency", type=float, metavar="RAD_S",
                   help="cut-off: modes below are resolved, above quasi-static (default: 30)")
    p.add_argument("--no-foreshortening", action="store_true",
                   help="drop the links' axial shortening (default: kept)")
    p.add_argument("--damping-ratio", type=float, help="modal damping ratio (default: 0)")
    p.add_argument("--high-mode-damping", type=float,
                   help="damping ratio of the modes above the cut-off (default: 0.01)")
    p.add_argument("--method", help="generalized-alpha, reference, or a scipy solver "
                                    "(DOP853, RK45, Radau, BDF, LSODA) for the reference method "
                                    "(default: generalized-alpha)")
    p.add_argument("--step", type=float, metavar="S", help="fixed generalised-alpha step [s] (default: adaptive)")
    p.add_argument("--rho-inf", type=float, help="generalised-alpha spectral radius at infinity (default: 0.98)")
    p.add_argument("--rtol", type=float, help="relative tolerance (default: 1e-6; reference 1e-9)")
    p.add_argument("--atol", type=float, help="absolute tolerance (default: 1e-9 m of payload motion)")
    p.add_argument("--max-step", type=float, metavar="S", help="largest adaptive step [s] (default: 0.1)")
    p.add_argument("--output", metavar="FILE.json|FILE.csv|-",
                   help="write the time series: CSV for *.csv, else JSON; - = JSON on stdout (default: not written)")
    p.set_defaults(func=_cmd_simulate)
    p = sub.add_parser("calibrate", help="fit named parameters to measured frequencies")
    p.add_argument("--params", metavar="FILE", help="starting parameters: " + PARAMS_HELP)
    p.add_argument("--measured", required=True, metavar="MEASURED.yaml",
                   help="measured cases (format: msg_docs/calibration.md)")
    p.add_argument("--fit", required=True, nargs="+", metavar="NAME",
                   help="parameters to fit, by YAML name (e.g. link1.flexural_rigidity)")
    p.add_argument("--model", choices=MODELS, default="full",
                   help="full (exact) or paper (the paper's determinant) formulation (default: %(default)s)")
    p.add_argument("--output", metavar="FITTED.yaml|-",
                   help="write the fitted parameter file; - = stdout (default: not written)")
    p.add_argument("--json", action="store_true", help="print JSON (msg_docs/calibration.md) (default: text)")
    p.set_defaults(func=_cmd_calibrate)
    p = sub.add_parser("sweep", help="design study: batched frequencies of many cases (study file, grid, "
                       "random), uncertainty propagation from a calibration")
    from .sweep import add_arguments
    add_arguments(p)
    p.set_defaults(func=_cmd_sweep)
    p = sub.add_parser("report", help="write the reproduction report (Markdown) into a folder")
    p.add_argument("--params", metavar="FILE", help=PARAMS_HELP)
    p.add_argument("--output", required=True, metavar="DIR",
                   help="folder for reproduction.md and figures/ (required; no default)")
    p.set_defaults(func=_cmd_report)
    p = sub.add_parser("urdf", help="URDF of the arm (robot_description) from the parameters")
    p.add_argument("--params", metavar="FILE", help="ROS-style parameter YAML (default: shipped data set)")
    p.add_argument("--joint-names", nargs=3, default=list(URDF_JOINTS), metavar=("J1", "J2", "J3"),
                   help="names of joints 1-3, as the simulator's joints parameter (default: %(default)s)")
    p.add_argument("--base-link", default=URDF_BASE, metavar="NAME",
                   help="root link, the simulator's frame_id (default: %(default)s)")
    p.add_argument("--output", default="-", metavar="FILE|-", help="where to write it (default: - = stdout)")
    p.set_defaults(func=_cmd_urdf)
    return parser


def _empty_option(args) -> str | None:
    """Name of the first option given as an empty (or blank) string, e.g. ``--joints ''``."""
    for name, value in vars(args).items():
        values = value if isinstance(value, list) else [value]
        if any(isinstance(v, str) and not v.strip() for v in values):
            return "--" + name.replace("_", "-")
    return None


def _one_line(text: str, limit: int = 400) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit] + "..."


def _blame(args, error) -> str:
    """The parameters outside the certified domain (srms_core.certify.blame) for a
    numerical failure whose message does not name them already, e.g. a LinAlgError of the
    reduced model; '' when all are inside or the parameters cannot be read."""
    if "certified domain" in str(error) or not hasattr(args, "params"):
        return ""
    try:
        from .certify import blame
        return blame(load_params(args.params))
    except Exception:  # noqa: BLE001 -- only a hint; the error itself is reported
        return ""


def _version() -> str:
    from importlib import metadata
    try:
        return metadata.version("srms_modal_ros")
    except metadata.PackageNotFoundError:  # a source tree without an install
        from . import __version__
        return __version__


def _reader_gone() -> int:
    """stdout's reader went away (``srms ... | head``): stop quietly, as a filter does."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())  # nothing left to flush at exit
    return 141  # 128 + SIGPIPE, what a shell shows for other tools


def main(argv=None) -> int:
    """Run the CLI; every error is one line on stderr and exit code 2 (no traceback)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    where = f"srms {args.command}: error:"
    empty = _empty_option(args)
    if empty:
        print(f"{where} {empty}: empty value", file=sys.stderr)
        return 2
    try:
        out = args.func(args)
        if isinstance(out, dict):
            from . import api  # json_safe: no NaN/Infinity tokens in the JSON
            text = json.dumps(api.json_safe(out), indent=1)
        else:
            text = out
    except BrokenPipeError:  # before OSError: the reader of stdout went away (srms ... | head)
        return _reader_gone()
    except (RuntimeError, ArithmeticError, MemoryError, RecursionError, LinAlgError) as e:
        # numerical failures (srms_core.certify.NumericalError names the parameters to blame;
        # before ValueError: LinAlgError is one)
        print(f"{where} {_one_line(e) or type(e).__name__}{_blame(args, e)}", file=sys.stderr)
        return 2
    except ValueError as e:
        print(f"{where} {_one_line(e)}", file=sys.stderr)
        return 2
    except OSError as e:  # e.g. an --output folder that cannot be written
        print(f"{where} {_one_line(f'{e.filename or e}: {e.strerror or type(e).__name__}')}", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 -- a bug must still end in one line, not a traceback
        print(f"{where} internal error ({type(e).__name__}: {_one_line(e, 200)})", file=sys.stderr)
        return 2
    if out is not None:  # None: the command wrote its own output (sweep rows, --output -, on stdout)
        stream = sys.stderr if getattr(args, "output", None) == "-" else sys.stdout
        try:
            print(text, file=stream, flush=True)
        except BrokenPipeError:
            return _reader_gone()
    return 0


if __name__ == "__main__":
    sys.exit(main())
