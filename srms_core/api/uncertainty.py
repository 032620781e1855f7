"""Frequency distributions of configurations from a calibration (schema
``srms.uncertainty/1``, msg_docs/json.md): every configuration solved for every draw
of the fitted parameters (:class:`srms_core.studies.uncertainty.FittedDistribution`) in one
sweep (:func:`srms_core.api.sweep.run_sweep`), summarised per configuration, as text,
and as a figure."""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from ..exact.batch import batch_frequencies
from ..model.validation import number
from ..studies.study_sources import CONFIG_COLUMNS, Study, product_study
from ..studies.uncertainty import FittedDistribution, load_calibration, summarize
from .plotting import available, pyplot
from .sweep import report_errors, run_sweep, study_of_args

__all__ = ["run_uncertainty", "uncertainty_text", "uncertainty_figure", "uncertainty_cli", "configuration_label",
           "number_or_text"]

SCHEMA = "srms.uncertainty/1"


def run_uncertainty(configs: Study, dist: FittedDistribution, n_samples: int, n_modes: int = 1,
                    seed: int = 0, percentiles: Sequence[float] = (5.0, 50.0, 95.0), output=None,
                    figure=None, source: str | None = None, **sweep_options) -> dict:
    """Frequency distributions of every configuration of ``configs`` (schema
    ``srms.uncertainty/1``, msg_docs/json.md).

    Parameters
    ----------
    configs : Study
        The configurations (rows without the fitted parameters' columns).
    dist : FittedDistribution
    n_samples : int
        Parameter draws, >= 1 (numpy default_rng(seed)).
    n_modes : int
    seed : int
    percentiles : sequence of float, each in [0, 100]
    output : path, optional
        Every draw's row (a sweep output, resumable), with its ``sample`` number.
    figure : path, optional
        PNG of the distributions (matplotlib, extra ``plots``).
    source : str, optional
        The calibration report's path, echoed in ``inputs``.
    **sweep_options
        Passed to :func:`srms_core.studies.sweep.run_sweep` (``chunk_size``, ``scheduler``, ...).
    """
    pct = [number("--percentiles", p, 0.0, 100.0) for p in percentiles]
    if not pct:
        raise ValueError("--percentiles: give at least one number in [0, 100]")
    clash = sorted(set(configs.columns) & {c for t in dist.targets for c in t})
    if clash:
        raise ValueError(f"the study sets fitted parameter(s) {clash}: they are drawn from the calibration; "
                         "drop those columns")
    samples, redrawn = dist.sample(n_samples, np.random.default_rng(seed))
    study = product_study(configs, samples)
    C = len(configs)
    omega = np.full((C * n_samples, n_modes), np.nan)
    checked = np.zeros(C * n_samples, dtype=bool)

    def collect(a, res):
        m = len(res["checked"])
        omega[a:a + m] = res["omega"]
        checked[a:a + m] = res["checked"]

    inputs = {"calibration": source, "samples": int(n_samples), "seed": int(seed)}
    summary = run_sweep(study, dist.arm, n_modes, output=output, on_chunk=collect, inputs_doc=inputs,
                        **sweep_options)
    stats = summarize(omega.reshape(C, n_samples, n_modes), checked.reshape(C, n_samples), pct)
    cases, good, errors, text = configs.cases(dist.arm)
    nominal = np.full((C, n_modes), np.nan)
    if cases is not None:
        nominal[good] = batch_frequencies(cases, n_modes).omega
    rows = []
    for i in range(C):
        row = {c: text[c][i] if c in ("joints", "base") else number_or_text(text[c][i]) for c in configs.echo_columns}
        row["nominal_rad_s"] = None if i in errors else [float(v) for v in nominal[i]]
        row.update(stats[i])
        row["error"] = errors.get(i)
        rows.append(row)
    report = {
        "schema": SCHEMA,
        "inputs": {"calibration": source, "samples": int(n_samples), "seed": int(seed), "n_modes": int(n_modes),
                   "percentiles": pct,
                   "parameters": [{"name": n, "targets": t, "value": float(v), "log_normal": bool(lg),
                                   "sigma_draw": float(math.sqrt(c))}
                                  for n, t, v, lg, c in zip(dist.names, dist.targets, dist.values, dist.log,
                                                            np.diag(dist.cov))],
                   "correlation": (dist.cov / np.outer(np.sqrt(np.diag(dist.cov)), np.sqrt(np.diag(dist.cov))))
                   .tolist(),
                   "params": dist.arm.to_nested()},
        "configurations": rows,
        "redrawn": int(redrawn),
        "summary": summary,
    }
    if output is not None:
        report["output"] = str(output)
    if figure is not None:
        uncertainty_figure(report, omega.reshape(C, n_samples, n_modes), checked.reshape(C, n_samples), figure)
        report["figure"] = str(figure)
    return report


def number_or_text(t):
    """A study cell's text as a float, or the text when it is not a number."""
    try:
        return float(t)
    except ValueError:
        return t


def configuration_label(row) -> str:
    """``1-0-1 fixed (90, 0, 0)`` of a report's configuration row."""
    th = ", ".join(f"{row[f'theta{k}_deg']:g}" if isinstance(row[f"theta{k}_deg"], float) else str(row[f"theta{k}_deg"])
                   for k in (1, 2, 3))
    return f"{row['joints']} {row['base']} ({th})"


def uncertainty_text(report: Mapping) -> str:
    """Human-readable table of a :func:`run_uncertainty` report."""
    i = report["inputs"]
    pct = [f"{p:g}" for p in i["percentiles"]]
    lines = [f"{i['samples']} draws of {', '.join(p['name'] for p in i['parameters'])} "
             f"(seed {i['seed']}); frequencies [rad/s]",
             f"{'configuration':<34}{'mode':>5}{'nominal':>12}{'mean':>12}{'std':>11}"
             + "".join(f"{'p' + p:>12}" for p in pct)]
    for row in report["configurations"]:
        if row["error"]:
            lines.append(f"{configuration_label(row)[:33]:<34}  {row['error']}")
            continue
        for k in range(i["n_modes"]):
            std = row["std_rad_s"][k] if row["std_rad_s"] else float("nan")
            lines.append(f"{configuration_label(row)[:33] if k == 0 else '':<34}{k + 1:>5}{row['nominal_rad_s'][k]:12.6g}"
                         f"{row['mean_rad_s'][k]:12.6g}{std:11.3g}"
                         + "".join(f"{row['percentiles_rad_s'][p][k]:12.6g}" for p in pct))
    s = report["summary"]
    lines.append(f"{s['rows']} rows ({s['errors']} bad, {s['fallback']} by the scalar fallback), "
                 f"{report['redrawn']} draws redrawn outside the allowed ranges")
    return "\n".join(lines)


def uncertainty_figure(report: Mapping, omega: np.ndarray, checked: np.ndarray, path) -> None:
    """Violin plot of each configuration's draws relative to its nominal frequency
    (omega / nominal - 1, in %), up to 3 modes, with the outer percentile band marked;
    ``omega`` (C, S, K), ``checked`` (C, S)."""
    if not available():
        raise ValueError("--figure needs matplotlib: pip install 'srms_modal_ros[plots]'")
    plt = pyplot()
    rows = report["configurations"]
    K = min(3, omega.shape[2])
    fig, axes = plt.subplots(K, 1, figsize=(max(6.0, 0.6 * len(rows) + 3), 3.2 * K), squeeze=False)
    pct = [f"{p:g}" for p in report["inputs"]["percentiles"]]
    for k in range(K):
        ax = axes[k, 0]
        rel, pos = [], []
        for c, row in enumerate(rows):
            if row["nominal_rad_s"] and np.count_nonzero(checked[c]) > 1:
                nom = row["nominal_rad_s"][k]
                rel.append(100.0 * (omega[c, checked[c], k] / nom - 1.0))
                pos.append(c)
                if row["percentiles_rad_s"] and len(pct) >= 2:
                    lo, hi = (100.0 * (row["percentiles_rad_s"][p][k] / nom - 1.0) for p in (pct[0], pct[-1]))
                    ax.vlines(c, lo, hi, color="C3", lw=2, label=f"p{pct[0]}..p{pct[-1]}" if len(pos) == 1 else None)
        if pos:
            ax.violinplot(rel, positions=pos, showmedians=True, widths=0.8)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_ylabel(f"omega_{k + 1} / nominal - 1 [%]")
        ax.grid(alpha=0.3)
        ax.set_xticks(range(len(rows)))
        ax.set_xticklabels([configuration_label(r) for r in rows] if k == K - 1 else [], rotation=60, ha="right", fontsize=7)
        if k == 0 and pos:
            ax.legend(fontsize=8)
    i = report["inputs"]
    fig.suptitle(f"{i['samples']} draws from the calibration of {', '.join(p['name'] for p in i['parameters'])}\n"
                 " nominal = fitted values", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def uncertainty_cli(args, progress=None):
    """``python -m srms_core sweep --samples N --from-calibration FIT.json``: the dict or text to print."""
    if args.samples is None or args.from_calibration is None:
        raise ValueError("uncertainty propagation needs both --samples N and --from-calibration FIT.json")
    if args.params is not None:
        raise ValueError("--from-calibration carries the fitted parameter set: drop --params")
    dist = load_calibration(args.from_calibration, args.scaled_sigma)
    configs = study_of_args(args, required=False)
    if configs is None:  # the calibrated parameter file's own configuration
        a = dist.arm
        configs = Study(list(CONFIG_COLUMNS), {"joints": np.array([a.joints_label], dtype=object),
                                         "base": np.array([a.base], dtype=object),
                                         **{f"theta{k + 1}_deg": np.array([a.theta_deg[k]], dtype=object)
                                            for k in range(3)}})
    rep = run_uncertainty(configs, dist, args.samples, args.modes, args.seed, args.percentiles, args.output,
                          args.figure, source=str(args.from_calibration), chunk_size=args.chunk_size,
                          scheduler=args.scheduler, workers=args.workers, restart=args.restart, progress=progress)
    args.exit_status = report_errors(rep["summary"])
    return rep if args.json else uncertainty_text(rep)

