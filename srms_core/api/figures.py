"""Figures of the reproduction report (matplotlib, optional extra ``plots``).

Each function computes its data from the core and writes one PNG; the report
works without them when matplotlib is absent (:func:`available`).
"""
from __future__ import annotations

import pathlib

import numpy as np

from ..model import paper_tables
from ..model.arm import ArmModel, parse_joints
from ..modes.shapes import compute_modes
from ..sim.outline import deflected_outline
from . import fundamentals
from .plotting import available, pyplot

__all__ = ["available", "pyplot", "mode_shapes", "frequency_sweeps", "arm_outline", "slew_response",
           "simulation_history", "dynamics_comparison", "line_data"]

#: Configurations of the paper's Figs. 2-9 (first mode, free and fixed base)
FIGURE_CONFIGS = ("0-1-1", "1-0-1", "1-1-0", "1-1-1")


def arm_outline(arm: ArmModel, ms=None, mode: int = 0, scale: float = 0.0, n: int = 41) -> np.ndarray:
    """Points (2n + 2, 2) [m] of the arm centreline O1 -> O2 -> O3 -> G, undeformed
    (``scale = 0``) or with mode ``mode`` of ``ms`` added ``scale`` times: the core's
    :func:`srms_core.sim.outline.deflected_outline` (exact payload motion), as the ROS
    markers draw it."""
    if ms is None or not scale:
        return deflected_outline(arm, n=n).polyline()
    return deflected_outline(ms, mode, scale, n=n).polyline()


def mode_shapes(arm: ArmModel, path: pathlib.Path) -> pathlib.Path:
    """First mode of the configurations of the paper's Figs. 2-9, free and fixed base."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 4, figsize=(14, 8), sharex=True, sharey=True)
    for col, joints in enumerate(FIGURE_CONFIGS):
        for row, base in enumerate(("free", "fixed")):
            case = arm.with_configuration(locked=parse_joints(joints), base=base)
            ms = compute_modes(case, 1)
            rigid = arm_outline(case)
            span = np.ptp(rigid, axis=0).max()
            peak = np.abs(arm_outline(case, ms, 0, 1.0) - rigid).max()
            scale = 0.15 * span / peak
            bent = arm_outline(case, ms, 0, scale)
            ax = axes[row, col]
            ax.plot(rigid[:, 0], rigid[:, 1], "k--", lw=1, label="undeformed")
            ax.plot(bent[:, 0], bent[:, 1], "C0-", lw=2, label=f"mode 1 (x{scale:.3g})")
            ax.plot([0], [0], "ks")
            ax.set_title(f"{joints} {base} base: {ms.omega[0]:.4f} rad/s")
            ax.set_aspect("equal")
            ax.set_xlim(-0.35 * span, 0.35 * span)
            ax.grid(alpha=0.3)
            if row == 1:
                ax.set_xlabel("x along Shuttle axis [m]")
            if col == 0:
                ax.set_ylabel("y [m]")
            ax.legend(loc="lower left", fontsize=8)
    fig.suptitle("First mode shape, theta = (90, 0, 0) deg (paper's Figs. 2-9); "
                 "deflection scaled for visibility")
    return _save(plt, fig, path)


def frequency_sweeps(arm: ArmModel, path: pathlib.Path, lagrange=None) -> pathlib.Path:
    """Fundamental vs theta2 (1-0-1) and theta3 (1-1-0), fixed base: exact full model,
    paper model, the paper's printed omega_det / omega_Lag, and optionally the
    reduced Lagrange model (``lagrange(case, theta_deg) -> omega``)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, joints, which, table in ((axes[0], "1-0-1", 1, paper_tables.TABLE2),
                                     (axes[1], "1-1-0", 2, paper_tables.TABLE3)):
        angles = np.linspace(0.0, 90.0, 19)
        thetas = [[90.0, 0.0, 0.0] for _ in angles]
        for theta, ang in zip(thetas, angles):
            theta[which] = ang
        cases = [arm.with_configuration(locked=parse_joints(joints), base="fixed", theta_deg=t) for t in thetas]
        curves = {"exact, full model": fundamentals(cases, "full"),  # one batch
                  "exact, paper model": fundamentals(cases, "paper")}
        lag = [lagrange(c, t) for c, t in zip(cases, thetas)] if lagrange is not None else []
        for (label, vals), style in zip(curves.items(), ("C0-", "C1--")):
            ax.plot(angles, vals, style, label=label)
        if lagrange is not None:
            ax.plot(angles, lag, "C2-.", label="Lagrange, modes at 0 deg")
        pts = sorted(table)
        ax.plot(pts, [table[p][0] for p in pts], "ko", label="paper omega_det")
        ax.plot(pts, [table[p][1] for p in pts], "k^", mfc="none", label="paper omega_Lag")
        ax.set_title(f"joints {joints}, fixed base (Table {which + 1})")
        _panel(ax, "fundamental frequency [rad/s]", f"theta{which + 1} [deg]")
    return _save(plt, fig, path)


def _panel(ax, ylabel: str, xlabel: str | None = None, legend: bool = True, **legend_kw) -> None:
    """The report's axes style: label(s), light grid, legend."""
    ax.set_ylabel(ylabel)
    if xlabel:
        ax.set_xlabel(xlabel)
    if legend:
        ax.legend(**legend_kw)
    ax.grid(alpha=0.3)


def _save(plt, fig, path, dpi: int = 90) -> pathlib.Path:
    """Lay out, write the PNG, close (no figure kept open)."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _run_title(report: dict) -> str:
    """One line naming a simulated run (``simulate_report`` output): its slew, joints, base, damping."""
    inputs = report.get("inputs", {})
    bb, rate = inputs.get("bang_bang"), inputs.get("rate")
    what = (f"bang-bang joint {bb[0]}: +-{bb[1]:g} N m, {bb[2]:g} s each" if bb else
            f"rate command joint {rate[0]}: {rate[1]:g} rad/s for {rate[2]:g} s" if rate else "free vibration")
    return (f"{what}; joints {inputs.get('joints_during_run', inputs.get('joints', ''))} during the run, "
            f"{inputs.get('base', '')} base, damping {inputs.get('damping_ratio', 0):g}")


def _deflection(ax, t, tip) -> None:
    """Payload-centre deflection [mm] (x, y and magnitude) on ``ax``; ``tip`` (N, >= 2) [mm]."""
    ax.plot(t, tip[:, 0], label="x (Shuttle axis)")
    ax.plot(t, tip[:, 1], label="y")
    ax.plot(t, np.hypot(tip[:, 0], tip[:, 1]), "k", lw=0.8, label="magnitude")
    _panel(ax, "payload-centre deflection [mm]")


def line_data(fig) -> dict:
    """{axes y label: {line label: (x, y)}} of the lines drawn on ``fig`` (what the PNG shows)."""
    return {ax.get_ylabel(): {ln.get_label(): (np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata()))
                              for ln in ax.get_lines()} for ax in fig.axes}


def slew_response(report: dict, path: pathlib.Path) -> pathlib.Path:
    """Joint angle and tip deflection of a simulated slew (``simulate_report`` output)."""
    plt = pyplot()
    t = np.asarray(report["t"])
    theta = np.degrees(np.asarray(report["theta"]))
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for j in range(3):
        axes[0].plot(t, theta[:, j] - theta[0, j], label=f"joint {j + 1}")
    _panel(axes[0], "joint angle change [deg]")
    _deflection(axes[1], t, 1e3 * np.asarray(report["tip_deflection"]))
    axes[1].set_xlabel("time [s]")
    fig.suptitle(_run_title(report))
    return _save(plt, fig, path)


def simulation_history(report: dict, path) -> dict:
    """PNG of a ``simulate_report``: payload-centre deflection (components and magnitude),
    joint angles and rates [deg, deg/s], energy, against time.  Returns :func:`line_data`
    of the figure written (each panel's curves, as plotted)."""
    if not available():
        raise ValueError("--figure needs matplotlib: pip install 'srms_modal_ros[plots]'")
    plt = pyplot()
    t = np.asarray(report["t"])
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    _deflection(axes[0], t, 1e3 * np.asarray(report["tip_deflection"]))
    for ax, key, unit in ((axes[1], "theta", "joint angle [deg]"), (axes[2], "theta_dot", "joint rate [deg/s]")):
        values = np.degrees(np.asarray(report[key]))
        for j in range(values.shape[1]):
            ax.plot(t, values[:, j], label=f"joint {j + 1}")
        _panel(ax, unit)
    axes[3].plot(t, np.asarray(report["energy"]), "k", label="total energy")
    _panel(axes[3], "energy [J]", "time [s]", legend=False)
    fig.suptitle(_run_title(report) + (" (partial: interrupted)" if report.get("partial") else ""))
    data = line_data(fig)
    _save(plt, fig, path)
    return data


def dynamics_comparison(cases: dict, path: pathlib.Path) -> pathlib.Path:
    """Payload-centre deflection of the simulator and of the independent multibody
    reference, and their difference (error band), one row per case of
    :func:`srms_core.api.reproduction.dynamics_reference`."""
    plt = pyplot()
    fig, axes = plt.subplots(len(cases), 2, figsize=(12, 3.2 * len(cases)), squeeze=False)
    for row, (name, c) in zip(axes, cases.items()):
        t, ref, ours = c["t"], 1e3 * np.asarray(c["reference"]), 1e3 * np.asarray(c["ours"])
        row[0].plot(t, np.hypot(*ref.T), "k", lw=1.6, label="reference (rigid finite elements)")
        row[0].plot(t, np.hypot(*ours.T), "C1", lw=0.8, label="srms simulator, defaults")
        row[0].set_ylabel("|deflection of G| [mm]")
        row[0].set_title(f"{c['title']}: peak {100 * c['peak_error']:+.2f} %")
        row[0].legend(fontsize=8)
        err = np.hypot(*(ours - ref).T)
        row[1].fill_between(t, 0.0, err, color="C3", alpha=0.5)
        row[1].set_ylabel("|ours - reference| [mm]")
        row[1].set_title(f"RMS {100 * c['rms_error']:.2g} % of the peak")
        for ax in row:
            ax.grid(alpha=0.3)
            ax.set_xlabel("time [s]")
    return _save(plt, fig, path, dpi=80)
