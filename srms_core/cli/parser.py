"""The CLI's argument parser (``python -m srms_core SUBCOMMAND ...``): every subcommand,
its options and their help with defaults; usage errors as one line and exit code 2.
Only argparse and the parameter names are needed here: the handlers
(:mod:`srms_core.cli.commands`) load the solvers when they run.
"""
from __future__ import annotations

import argparse
import sys
from importlib import metadata

from .. import __version__
from ..api.urdf import COMMAND_INTERFACES as URDF_INTERFACES
from ..api.urdf import DEFAULT_BASE_LINK as URDF_BASE
from ..api.urdf import DEFAULT_JOINT_NAMES as URDF_JOINTS
from ..api.urdf import ROS2_CONTROL as URDF_ROS2_CONTROL
from ..model.arm import BASES
from ..studies.sweep import DEFAULT_CHUNK
from . import commands

__all__ = ["build_parser", "add_sweep_arguments", "add_shape_arguments", "add_shaper_arguments", "add_slew_arguments",
           "add_simulator_arguments", "add_case_arguments", "add_ensemble_arguments", "MODELS", "PARAMS_HELP", "DESCRIPTION"]

#: First line of ``srms --help``
DESCRIPTION = "Command line: ``python -m srms_core SUBCOMMAND ...`` (also the ``srms`` script)."
MODELS = ("full", "paper")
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


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="srms", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("frequencies", help="natural frequencies of one configuration")
    _add_model_options(p)
    p.set_defaults(func=commands.cmd_frequencies)
    p = sub.add_parser("modes", help="mode shapes, polynomial fits, generalised mass")
    _add_model_options(p, modes_default=3)
    p.add_argument("--samples", type=int, default=21, help="points per link in the sampled shapes (default: %(default)s)")
    p.add_argument("--tolerance", type=float, default=1e-3,
                   help="max relative deviation of the polynomial fit (default: %(default)s)")
    p.set_defaults(func=commands.cmd_modes)
    p = sub.add_parser("table1", help="the paper's Tables 1-3 beside the model")
    p.add_argument("--params", metavar="FILE", help=PARAMS_HELP + "; the configurations are the paper's")
    p.add_argument("--model", choices=MODELS, default="full",
                   help="full (exact) or paper (the paper's determinant) formulation (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print JSON (msg_docs/json.md) (default: text)")
    p.set_defaults(func=commands.cmd_table1)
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
    p.set_defaults(func=commands.cmd_lagrange)
    p = sub.add_parser("simulate", help="time simulation of the reduced flexible dynamics")
    _add_model_options(p, modes_default=None)
    p.add_argument("--duration", type=float, required=True, metavar="S", help="simulated time [s]")
    add_slew_arguments(p)
    p.add_argument("--command-file", metavar="FILE.csv",
                   help="time-varying commands: a t column and <joint>.<effort|velocity|position> columns, "
                        "linear between rows (msg_docs/json.md) (default: none)")
    p.add_argument("--initial-modal", nargs="+", type=float, metavar="Q",
                   help="initial elastic coordinates (default: at rest)")
    p.add_argument("--initial-static-load", nargs=2, type=float, metavar=("FX", "FY"),
                   help="start from the static deflection under this force at the payload centre "
                        "[N, Shuttle frame], all joints locked (default: undeformed)")
    p.add_argument("--sample-dt", type=float, metavar="S", help="output interval [s] (default: duration/1000, <= 0.5)")
    add_simulator_arguments(p)
    p.add_argument("--output", metavar="FILE.json|FILE.csv|-",
                   help="write the time series: CSV for *.csv, else JSON; - = JSON on stdout (default: not written)")
    p.add_argument("--figure", metavar="FILE.png", help="plot of the payload deflection, joint angles and rates, "
                   "and energy against time (matplotlib) (default: none)")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr (default: shown on a terminal)")
    add_shaper_arguments(p)
    p.set_defaults(func=commands.cmd_simulate)
    p = sub.add_parser("shape", help="input shaper of a released joint's drive: impulses, modes shaped, added "
                       "time, residual-vibration sensitivity (docs/shaping.md)")
    add_shape_arguments(p)
    p.set_defaults(func=commands.cmd_shape)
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
    p.set_defaults(func=commands.cmd_calibrate)
    p = sub.add_parser("sweep", help="design study: batched frequencies of many cases (study file, grid, "
                       "random), uncertainty propagation from a calibration")
    add_sweep_arguments(p)
    p.set_defaults(func=commands.cmd_sweep)
    p = sub.add_parser("ensemble", help="one slew simulated over sampled parameters (a calibration's covariance, "
                       "ranges) and configurations: distributions of peak deflection and residual vibration")
    add_ensemble_arguments(p)
    p.set_defaults(func=commands.cmd_ensemble)
    p = sub.add_parser("report", help="write the reproduction report (Markdown) into a folder")
    p.add_argument("--params", metavar="FILE", help=PARAMS_HELP)
    p.add_argument("--output", required=True, metavar="DIR",
                   help="folder for reproduction.md and figures/ (required; no default)")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr (default: shown on a terminal)")
    p.set_defaults(func=commands.cmd_report)
    p = sub.add_parser("urdf", help="URDF of the arm (robot_description) from the parameters")
    p.add_argument("--params", metavar="FILE", help="ROS-style parameter YAML (default: shipped data set)")
    p.add_argument("--joint-names", nargs=3, default=list(URDF_JOINTS), metavar=("J1", "J2", "J3"),
                   help="names of joints 1-3, as the simulator's joints parameter (default: %(default)s)")
    p.add_argument("--base-link", default=URDF_BASE, metavar="NAME",
                   help="root link, the simulator's frame_id (default: %(default)s)")
    p.add_argument("--ros2-control", choices=tuple(URDF_ROS2_CONTROL),
                   help="add the <ros2_control> block of this hardware interface: topic_based = "
                        "topic_based_ros2_control on joint_commands / joint_states (default: none)")
    p.add_argument("--command-interface", choices=URDF_INTERFACES, default="velocity",
                   help="with --ros2-control: the command interface of every joint, as the simulator's "
                        "command_interface parameter (default: %(default)s)")
    p.add_argument("--output", default="-", metavar="FILE|-", help="where to write it (default: - = stdout)")
    p.set_defaults(func=commands.cmd_urdf)
    return parser


SHAPERS = ("zv", "zvd", "ei", "auto")


def add_slew_arguments(p) -> None:
    """``simulate``'s slew inputs (also ``ensemble``'s)."""
    p.add_argument("--bang-bang", metavar="JOINT:TORQUE_NM:T_HALF_S",
                   help="JOINT (1-3) torque +T for T_HALF_S, then -T for T_HALF_S (joint brake released) "
                        "(default: none)")
    p.add_argument("--smooth-bang-bang", metavar="JOINT:TMAX_NM:T_HALF_S",
                   help="JOINT (1-3) torque TMAX/2 (1 - cos(2 pi t/T_HALF_S)) for T_HALF_S, then its negative "
                        "(brake released) (default: none)")
    p.add_argument("--rate", metavar="JOINT:RAD_S:T_S[:T_BRAKE_S]",
                   help="JOINT (1-3) rate command for T_S, then 0 (brake on again at T_BRAKE_S) (default: none)")


def add_simulator_arguments(p) -> None:
    """``simulate``'s simulator options (also ``ensemble``'s)."""
    p.add_argument("--basis", choices=("craig-bampton", "modes", "clamped-free"),
                   help="link shapes (default: craig-bampton)")
    p.add_argument("--modes-per-link", type=int,
                   help="shapes per link of the modes/clamped-free bases (default: 1)")
    p.add_argument("--max-frequency", type=float, metavar="RAD_S",
                   help="cap on the resolved modes: those below are resolved, above quasi-static (default: "
                        "automatic, the modes the inputs excite above 30)")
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


def add_shaper_arguments(p) -> None:
    """``simulate``'s shaper options."""
    p.add_argument("--shaper", choices=SHAPERS, help="convolve the one slew input (--rate, --bang-bang, "
                   "--smooth-bang-bang) with this input shaper, designed over its planned path (default: none)")
    p.add_argument("--shaper-modes", type=int, default=3, metavar="N",
                   help="most vibration modes the shaper covers (default: %(default)s)")
    p.add_argument("--vibration-tolerance", type=float, default=0.05, metavar="V",
                   help="EI's vibration tolerance and the band designs' residual target, in (0, 1) "
                        "(default: %(default)s)")


def add_shape_arguments(p) -> None:
    """The ``shape`` subcommand's options (argparse)."""
    _add_model_options(p, modes_default=3)
    p.add_argument("--joint", type=int, required=True, metavar="J", help="the driven (released) joint, 1-3")
    p.add_argument("--shaper", choices=SHAPERS, default="auto",
                   help="zv, zvd, ei, or auto (the shortest meeting the residual target over the band) "
                        "(default: %(default)s)")
    p.add_argument("--drive", choices=("velocity", "effort", "position"),
                   help="the joint's drive (default: the base profile's, else velocity: the rate servo)")
    p.add_argument("--rate", metavar="JOINT:RAD_S:T_S", help="base profile: a rate slew (as simulate) (default: none)")
    p.add_argument("--bang-bang", metavar="JOINT:TORQUE_NM:T_HALF_S", help="base profile: step bang-bang torque "
                   "(default: none)")
    p.add_argument("--smooth-bang-bang", metavar="JOINT:TMAX_NM:T_HALF_S",
                   help="base profile: 1 - cos bang-bang torque (default: none)")
    p.add_argument("--slew-deg", type=float, metavar="DEG",
                   help="planned motion of the joint [deg]: the design covers the band the modes sweep "
                        "(default: the base profile's, else 0)")
    p.add_argument("--vibration-tolerance", type=float, default=0.05, metavar="V",
                   help="EI's vibration tolerance and the band designs' residual target, in (0, 1) "
                        "(default: %(default)s)")
    p.add_argument("--damping-ratio", type=float, default=0.0, help="modal damping ratio (default: %(default)s)")
    p.add_argument("--from-calibration", metavar="FIT.json",
                   help="calibration report (`calibrate --json`): its fitted parameters, and its spread sets "
                        "the insensitivity (default: none)")
    p.add_argument("--figure", metavar="FILE.png", help="plot of the sensitivity curves (matplotlib) (default: none)")
    p.add_argument("--output", metavar="CMDS.csv|-",
                   help="the shaped base profile as a --command-file (default: not written)")


def add_case_arguments(p) -> None:
    """The configurations of ``sweep`` and ``ensemble``: --study, --grid or --random."""
    src = p.add_argument_group("cases (one of)")
    src.add_argument("--study", metavar="FILE.csv|FILE.yaml", help="one row per case (columns: msg_docs/json.md) (default: none)")
    src.add_argument("--grid", action="append", metavar="NAME=VALUES",
                     help="a grid axis: START:STOP:COUNT, a comma list, or 'all' for joints/base; repeat for "
                          "the product (the first varies slowest) (default: none)")
    src.add_argument("--random", type=int, metavar="N", help="N random configurations (brakes, base, angles) (default: none)")


def add_sweep_arguments(p) -> None:
    """The ``sweep`` subcommand's options (argparse)."""
    add_case_arguments(p)
    p.add_argument("--seed", type=int, default=0, help="seed of --random and --samples (default: %(default)s)")
    p.add_argument("--params", metavar="FILE", help="parameter YAML for every column a case does not give (default: shipped data set)")
    p.add_argument("--modes", type=int, default=1, metavar="K", help="flexible frequencies per case (default: %(default)s)")
    p.add_argument("--output", metavar="FILE.csv|FILE.json|-",
                   help="written in chunks as they finish; an existing output of the same study is continued; "
                        "- = the rows on stdout (default: stdout)")
    p.add_argument("--restart", action="store_true", help="discard an existing --output instead of continuing it (default: continue)")
    p.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK, metavar="M", help="cases per chunk (default: %(default)s)")
    p.add_argument("--scheduler", metavar="processes|ADDRESS",
                   help="Dask: a local cluster of worker processes, or a running scheduler (tcp://host:8786); "
                        "needs the extra 'scale' (default: this process)")
    p.add_argument("--workers", type=int, metavar="W", help="workers of --scheduler processes (default: CPUs)")
    u = p.add_argument_group("uncertainty propagation")
    u.add_argument("--samples", type=int, metavar="N", help="draws of the fitted parameters per configuration (default: none)")
    u.add_argument("--from-calibration", metavar="FIT.json",
                   help="the report of `calibrate --json` (fitted values, sigma, correlation) (default: none)")
    u.add_argument("--scaled-sigma", action="store_true", help="draw with sigma_scaled (inflated by the misfit) (default: sigma)")
    u.add_argument("--percentiles", type=float, nargs="+", default=[5.0, 50.0, 95.0], metavar="P",
                   help="percentiles of each distribution (default: %(default)s)")
    u.add_argument("--figure", metavar="FILE.png", help="plot of the distributions (matplotlib) (default: none)")
    p.add_argument("--json", action="store_true", help="print JSON (the rows, or the summary with --output) (default: text/CSV)")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr (default: shown on a terminal)")



def add_ensemble_arguments(p) -> None:
    """The ``ensemble`` subcommand's options (argparse; msg_docs/ensemble.md)."""
    d = p.add_argument_group("parameter draws (one or both)")
    d.add_argument("--samples", type=int, required=True, metavar="N",
                   help="draws per configuration (members = configurations x N) (required)")
    d.add_argument("--from-calibration", metavar="FIT.json",
                   help="draw the fitted parameters from the report of `calibrate --json` (default: none)")
    d.add_argument("--scaled-sigma", action="store_true", help="draw with sigma_scaled (default: sigma)")
    d.add_argument("--range", action="append", metavar="NAME=LOW:HIGH",
                   help="draw parameter NAME uniformly in [LOW, HIGH); repeat for more (default: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws and of --random (default: %(default)s)")
    p.add_argument("--params", metavar="FILE", help="the nominal parameters (not with --from-calibration) "
                   "(default: shipped data set)")
    add_case_arguments(p)
    s = p.add_argument_group("the slew (one of; as simulate)")
    add_slew_arguments(s)
    add_shaper_arguments(s)
    s.add_argument("--settle", type=float, default=60.0, metavar="S",
                   help="residual-vibration window after the end of the (shaped) move [s]; each member runs "
                        "for move + S (default: %(default)s)")
    s.add_argument("--sample-dt", type=float, metavar="S", help="output interval [s] (default: run/1000, <= 0.5)")
    add_simulator_arguments(p.add_argument_group("simulator (as simulate)"))
    p.add_argument("--percentiles", type=float, nargs="+", default=[5.0, 50.0, 95.0], metavar="P",
                   help="percentiles of each distribution (default: %(default)s)")
    p.add_argument("--output", metavar="FILE.csv|FILE.json",
                   help="every member's row, written chunk by chunk; an existing output of the same ensemble "
                        "is continued (default: not written)")
    p.add_argument("--restart", action="store_true", help="discard an existing --output instead of continuing it "
                   "(default: continue)")
    p.add_argument("--chunk-size", type=int, metavar="M",
                   help="members per chunk (default: 4, srms_core.studies.ensemble.DEFAULT_CHUNK)")
    p.add_argument("--scheduler", metavar="processes|ADDRESS",
                   help="Dask: a local cluster of worker processes, or a running scheduler (tcp://host:8786) "
                        "(default: this process)")
    p.add_argument("--workers", type=int, metavar="W", help="workers of --scheduler processes (default: CPUs)")
    p.add_argument("--figure", metavar="FILE.png", help="histograms of the members (matplotlib) (default: none)")
    p.add_argument("--json", action="store_true", help="print the srms.ensemble/1 report (default: text)")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr (default: shown on a terminal)")


def _version() -> str:
    try:
        return metadata.version("srms_modal_ros")
    except metadata.PackageNotFoundError:  # a source tree without an install
        return __version__
