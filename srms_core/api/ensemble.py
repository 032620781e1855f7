"""Ensembles of simulations (``python -m srms_core ensemble``, schema ``srms.ensemble/1``,
msg_docs/ensemble.md): one slew simulated for every configuration x parameter draw, and
the distributions of its peak payload deflection, residual vibration and final angle.

Draws come from a calibration's covariance (:class:`srms_core.studies.uncertainty.FittedDistribution`,
as ``sweep --samples --from-calibration``) and/or uniform ``--range NAME=LOW:HIGH``; the
configurations from ``--study``/``--grid``/``--random`` (:func:`srms_core.api.sweep.study_of_args`).
The members run in chunks (:func:`srms_core.studies.ensemble.simulate_chunk`) through the
sweep's loop (:func:`srms_core.api.sweep.run_chunks`: one process or Dask), written as they
finish, resumable with the sweep's lock and resume record (:mod:`srms_core.api.sweep_output`).
"""
from __future__ import annotations

import math
import os
import time
from typing import Callable, Mapping, Sequence

import numpy as np

from ..model.arm import SPEC_BY_NAME, ArmModel, load_params
from ..model.validation import choice, integer, number
from ..shaping.design import KINDS, simulation_shaper
from ..shaping.shapers import check_vibration_tolerance
from ..sim.scenarios import released
from ..sim.simulator import Simulator
from ..studies.ensemble import (
    DEFAULT_CHUNK,
    RESULT_COLUMNS,
    MemberInput,
    SlewPlan,
    distribution,
    simulate_chunk,
    simulate_member,
)
from ..studies.study_sources import Study, column_spec, grid_study, product_study
from ..studies.uncertainty import FittedDistribution, load_calibration
from .ensemble_output import MEMBERS_SCHEMA, MembersCsv, ensemble_figure, ensemble_text, members_writer
from .shaping import base_profile
from .simulation import parse_bang_bang, parse_rate
from .sweep import report_errors, run_chunks, study_of_args
from .sweep_output import ResumeRecord, inputs_digest, lock_output
from .uncertainty import number_or_text

__all__ = ["run_ensemble", "ensemble_cli", "parse_ranges", "draw_parameters", "SCHEMA", "MAX_MEMBERS", "SIM_OPTIONS"]

SCHEMA = "srms.ensemble/1"
#: Most members of an ensemble (configurations x draws): a member takes about a second
MAX_MEMBERS = 100_000
#: The simulator options of ``simulate`` an ensemble takes (argparse dest names)
SIM_OPTIONS = ("basis", "max_frequency", "modes_per_link", "damping_ratio", "high_mode_damping", "method", "step",
               "rho_inf", "rtol", "atol", "max_step")


def parse_ranges(items: Sequence[str]) -> list[tuple[str, float, float]]:
    """``['payload.mass=1e4:3e4', ...]`` -> [(column, low, high)]; ValueError naming the option for
    a bad form, an unknown or configuration column, LOW >= HIGH, or an end outside the
    parameter's allowed range (msg_docs/parameters.md)."""
    out = []
    for item in items or ():
        if "=" not in item:
            raise ValueError(f"--range {item}: expected NAME=LOW:HIGH, e.g. payload.mass=1e4:3e4")
        name, spec = (s.strip() for s in item.split("=", 1))
        try:
            target = column_spec(name)
        except ValueError as e:
            raise ValueError(f"--range {name}: {e}") from None
        if target is None:
            raise ValueError(f"--range {name}: a configuration column: give configurations with --grid, --study "
                             "or --random")
        if any(c == name for c, _, _ in out):
            raise ValueError(f"--range {name} given twice")
        parts = spec.split(":")
        try:
            lo, hi = (float(p) for p in parts) if len(parts) == 2 else (math.nan, math.nan)
        except ValueError:
            lo = hi = math.nan
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"--range {name}={spec}: expected LOW:HIGH, two finite numbers with LOW < HIGH")
        p = SPEC_BY_NAME[target[0]]
        for end, v in (("LOW", lo), ("HIGH", hi)):
            if not p.admits(np.array([v]))[0]:
                raise ValueError(f"--range {name}={spec}: {end} {v:g} is outside the allowed range of {target[0]} "
                                 f"({p.range_text().replace('3 finite numbers, each', 'a finite number')} [{p.unit}])")
        out.append((name, lo, hi))
    return out


def draw_parameters(n: int, seed: int, dist: FittedDistribution | None, ranges) -> tuple[dict, int]:
    """``n`` parameter draws from numpy's default_rng(seed): the calibration's first (as
    ``sweep --samples``), then each range uniformly, in the order given; ({column: (n,)}, redrawn)."""
    rng = np.random.default_rng(seed)
    cols, redrawn = dist.sample(n, rng) if dist is not None else ({}, 0)
    for name, lo, hi in ranges:
        if name in cols:
            raise ValueError(f"--range {name}: a parameter of the calibration: it is drawn from its covariance")
        cols[name] = rng.uniform(lo, hi, n)
    return cols, redrawn


def _plans(configs: Study, base: ArmModel, slew, shaper, shaper_options: dict, settle: float, shared: MemberInput):
    """Per configuration: its plan (or error text), its shaper summary, its nominal member(s)."""
    joint, drive, profile, t_move = slew
    cases, good, errors, text = configs.cases(base)
    plans, docs = {i: f"study {e}" for i, e in errors.items()}, {}
    for k, i in enumerate(good):
        arm = cases.arm(k)
        unshaped = SlewPlan(joint, drive, profile, t_move, settle)
        doc = {}
        try:
            plan = unshaped
            if shaper is not None:
                sim = Simulator(released(arm, [joint]), **shared.sim_options)
                shaped, doc["shaper"] = simulation_shaper(
                    sim.arm, joint, drive, profile, t_move, shaper, damping_ratio=sim.damping_ratio,
                    max_frequency=sim.max_frequency, drive_params=sim.drives.params,
                    settings=sim.simulator_settings, **shaper_options)
                plan = SlewPlan(joint, drive, shaped, doc["shaper"]["move_end_s"], settle)
            doc["nominal"] = simulate_member(arm, plan, shared)
            if shaper is not None:
                doc["unshaped_nominal"] = simulate_member(arm, unshaped, shared)
        except ValueError as e:
            if len(configs) == 1:
                raise
            plans[i] = " ".join(str(e).split())
            continue
        plans[i], docs[i] = plan, doc
    return plans, docs, text


def run_ensemble(configs: Study, samples: Mapping[str, np.ndarray], base: ArmModel, *, rate=None, bang_bang=None,
                 smooth_bang_bang=None, shaper: str | None = None, shaper_modes: int = 3,
                 vibration_tolerance: float = 0.05, settle: float = 60.0, sample_dt: float | None = None,
                 sim_options: Mapping | None = None, percentiles: Sequence[float] = (5.0, 50.0, 95.0), output=None,
                 chunk_size: int = DEFAULT_CHUNK, scheduler: str | None = None, workers: int | None = None,
                 restart: bool = False, progress: Callable | None = None, on_chunk: Callable | None = None,
                 figure=None, inputs_doc: Mapping | None = None) -> dict:
    """Simulate one slew for every configuration of ``configs`` x every draw of ``samples``
    (schema ``srms.ensemble/1``, msg_docs/json.md).

    Parameters
    ----------
    configs : Study
        The configurations (rows without the drawn columns).
    samples : mapping
        Column -> (S,) drawn values (:func:`draw_parameters`), the same for every configuration.
    base : ArmModel
        The nominal model: every value a member does not draw; the shaper is designed on it.
    rate, bang_bang, smooth_bang_bang : str
        The slew, exactly one, in ``simulate``'s syntax (a rate without T_BRAKE_S).
    shaper : 'zv', 'zvd', 'ei' or 'auto', optional
        Designed once per configuration on the nominal model (``simulate --shaper``), the same
        shaped command driving every member of it.
    settle : float > 0 [s]
        Residual window after the end of the (shaped) move.
    sample_dt : float [s], optional
    sim_options : mapping, optional
        :class:`~srms_core.sim.simulator.Simulator` options.
    percentiles : sequence of float in [0, 100]
    output : path, optional
        Every member's row (``.csv`` or ``.json``), written chunk by chunk, resumable.
    chunk_size, scheduler, workers, restart, progress
        As :func:`srms_core.api.sweep.run_sweep`.
    on_chunk : callable(offset, result), optional
        After each computed chunk is written (it may raise KeyboardInterrupt).
    figure : path, optional
        PNG histograms (matplotlib).
    inputs_doc : mapping, optional
        Echoed in ``inputs`` (the sources of configurations and draws).
    """
    pct = [number("--percentiles", p, 0.0, 100.0) for p in percentiles]
    if not pct:
        raise ValueError("--percentiles: give at least one number in [0, 100]")
    settle = number("--settle", settle, 0.0, 1e5, low_open=True, unit="s")
    if sample_dt is not None:
        sample_dt = number("--sample-dt", sample_dt, 0.0, settle / 6.0, low_open=True, unit="s")
    chunk_size = integer("--chunk-size", chunk_size, 1)
    drawn = {k: np.asarray(v, dtype=float) for k, v in samples.items()}
    per = len(next(iter(drawn.values()))) if drawn else 0
    if not per:
        raise ValueError("no parameter draws: give --from-calibration FIT.json and/or --range NAME=LOW:HIGH")
    clash = sorted(set(configs.columns) & set(drawn))
    if clash:
        raise ValueError(f"the study{_named(inputs_doc)} sets drawn parameter(s) {clash} (--range, "
                         "--from-calibration): drop those columns")
    n = len(configs) * per
    if n > MAX_MEMBERS:
        raise ValueError(f"--samples: {len(configs)} configurations x {per} draws = {n} members, above the bound "
                         f"of {MAX_MEMBERS}")
    given = [(name, v) for name, v in (("rate", rate), ("bang_bang", bang_bang),
                                       ("smooth_bang_bang", smooth_bang_bang)) if v is not None]
    if len(given) != 1:
        raise ValueError("an ensemble simulates one slew: give exactly one of --rate, --bang-bang, --smooth-bang-bang")
    j1 = (parse_rate if given[0][0] == "rate" else lambda t: parse_bang_bang(t, given[0][0]))(given[0][1])[0]
    drive, profile, t_move = base_profile(j1, rate, bang_bang, smooth_bang_bang)
    shared = MemberInput(sample_dt, dict(sim_options or {}))
    if shaper is not None:  # answered once, before any configuration, not as an error in each row
        choice("--shaper", shaper, KINDS)
        shaper_modes = integer("--shaper-modes", shaper_modes, 1, 40)
        vibration_tolerance = check_vibration_tolerance(vibration_tolerance, "--vibration-tolerance")
    shaper_options = {"modes": shaper_modes, "vibration_tolerance": vibration_tolerance}
    study = product_study(configs, drawn)
    inputs = study.echo_columns
    columns = inputs + list(RESULT_COLUMNS) + ["error"]
    slew = {"rate": rate, "bang_bang": bang_bang, "smooth_bang_bang": smooth_bang_bang, "shaper": shaper,
            "shaper_modes": shaper_modes, "vibration_tolerance": vibration_tolerance, "settle_s": settle,
            "sample_dt_s": sample_dt, "simulator": dict(shared.sim_options)}
    doc = dict(inputs_doc or {}, members=n, draws=per, configurations=len(configs), **slew,
               params=base.to_nested())
    values = np.full((n, len(RESULT_COLUMNS)), np.nan)
    ok = np.zeros(n, dtype=bool)
    errors: list = [""] * n
    summary = {"members": n, "computed": 0, "resumed": 0, "errors": 0, "scheduler": scheduler or "none",
               "workers": workers, "chunk_size": int(chunk_size)}
    lock = record = None
    start = 0
    writer = None
    if output is not None:
        output = str(output)
        writer = members_writer(output, columns, doc)
        lock = lock_output(output)  # held until the end: a second run on this output is refused
    try:
        if output is not None:
            fmt = "csv" if isinstance(writer, MembersCsv) else "json"
            record = ResumeRecord(output, inputs_digest(fmt, columns, 0, {"params": base.to_nested(), **slew}, study))
            if os.path.exists(output) and os.path.getsize(output) and not restart:
                start = record.resume()  # refuses other inputs or a changed file; cuts back to the record
                old = writer.read_results(len(inputs))
                if len(old) != start:
                    raise ValueError(f"output {output} holds {len(old)} complete rows, its record {record.path} "
                                     f"{start}: use another output or --restart")
                for i, (v, e) in enumerate(old):
                    values[i], errors[i], ok[i] = v, e, not e
                summary["resumed"] = start
        # bad simulator options answered before any member, after the output's checks (they need no simulator)
        Simulator(released(base, [j1 - 1]), **shared.sim_options)
        if record is not None and not start:
            record.start()
        plans, docs, config_text = _plans(configs, base, (j1 - 1, drive, profile, t_move), shaper, shaper_options,
                                          settle, shared)  # after the resume check: a refusal costs no simulation
        _run(study, base, plans, shared, per, start, chunk_size, scheduler, workers, output, record, writer, inputs,
             columns, summary, (values, ok, errors), progress, on_chunk)
    finally:
        if lock is not None:
            lock.close()
    summary["errors"] = int(np.count_nonzero(~ok))
    summary["first_errors"] = [e for e in errors if e][:20]
    report = {"schema": SCHEMA, "inputs": dict(doc, percentiles=pct),
              "configurations": _configurations(configs, config_text, plans, docs, values, ok, per, pct),
              "summary": summary}
    if output is not None:
        report["output"] = output
    if figure is not None:
        ensemble_figure(report, values.reshape(len(configs), per, -1), figure)
        report["figure"] = str(figure)
    return report


def _named(inputs_doc) -> str:
    """' (--study FILE)' when the configurations came from a study file (``inputs_doc``)."""
    study = ((inputs_doc or {}).get("configurations_from") or {}).get("study")
    return f" (--study {study})" if study else ""


def _run(study, base, plans, shared, per, start, chunk_size, scheduler, workers, output, record, writer, inputs,
         columns, summary, into, progress, on_chunk) -> None:
    values, ok, errors = into
    n = len(study)
    bv = dict(base.values)  # plain, picklable for the Dask workers
    jobs = []
    for a in range(start, n, chunk_size):
        b = min(a + chunk_size, n)
        jobs.append((bv, study.slice(a, b), {c: plans[c] for c in range(a // per, (b - 1) // per + 1)}, shared, per, a))
    t0 = time.perf_counter()
    out = writer if writer is not None else MembersCsv(None, columns)

    def render(job, res):
        return out.rows(res, inputs, job[5]), len(job[1])

    def after(job, res):
        a, m = job[5], len(job[1])
        values[a:a + m], ok[a:a + m], errors[a:a + m] = res["values"], res["ok"], res["error"]
        summary["computed"] += m
        if on_chunk is not None:
            on_chunk(a, res)
        if progress is not None:
            progress((a + m) / n)

    def finish():
        elapsed = time.perf_counter() - t0
        summary.update(elapsed_s=elapsed, members_per_s=summary["computed"] / elapsed if elapsed > 0 else None)
        return out.footer({**summary, "errors": int(np.count_nonzero(~ok))})

    run_chunks(simulate_chunk, jobs, scheduler, workers, output, start, record, out.header(), render, after, finish)


def _configurations(configs, text, plans, docs, values, ok, per, pct) -> list:
    rows = []
    for i in range(len(configs)):
        row = {c: text[c][i] if c in ("joints", "base") else number_or_text(text[c][i]) for c in configs.echo_columns}
        sel = slice(i * per, (i + 1) * per)
        v, good = values[sel], ok[sel]
        row["members"] = int(per)
        row["errors"] = int(np.count_nonzero(~good))
        row["error"] = plans[i] if isinstance(plans[i], str) else None
        row.update(docs.get(i, {}))
        for k, c in enumerate(RESULT_COLUMNS[:4]):
            row[c] = distribution(v[good, k], pct)
        un = docs.get(i, {}).get("unshaped_nominal")
        if un and row["residual_rms_m"] and un["residual_rms_m"] > 0:
            row["residual_rms_over_unshaped_nominal"] = {p: x / un["residual_rms_m"]
                                                        for p, x in row["residual_rms_m"]["percentiles"].items()}
        rows.append(row)
    return rows


def ensemble_cli(args, progress=None):
    """``python -m srms_core ensemble``: the dict (``--json``) or text to print."""
    n = integer("--samples", args.samples, 1, MAX_MEMBERS)
    if args.from_calibration is not None and args.params is not None:
        raise ValueError("--from-calibration carries the fitted parameter set: drop --params")
    ranges = parse_ranges(args.range)
    try:
        dist = load_calibration(args.from_calibration, args.scaled_sigma) if args.from_calibration is not None else None
    except ValueError as e:
        raise ValueError(f"--from-calibration: {e}") from None
    if dist is None and not ranges:
        raise ValueError("no parameter draws: give --from-calibration FIT.json and/or --range NAME=LOW:HIGH")
    base = dist.arm if dist is not None else load_params(args.params)
    configs = study_of_args(args, required=False)
    if configs is None:  # the parameter file's own configuration
        configs = grid_study([f"joints={base.joints_label}", f"base={base.base}"]
                             + [f"theta{k + 1}_deg={base.theta_deg[k]!r}" for k in range(3)])
    samples, redrawn = draw_parameters(n, args.seed, dist, ranges)
    sim_options = {k: getattr(args, k) for k in SIM_OPTIONS if getattr(args, k) is not None}
    if args.no_foreshortening:
        sim_options["foreshortening"] = False
    doc = {"calibration": args.from_calibration, "scaled_sigma": bool(args.scaled_sigma),
           "ranges": [{"name": c, "low": lo, "high": hi} for c, lo, hi in ranges], "seed": args.seed,
           "redrawn": redrawn, "params_file": args.params,
           "configurations_from": {"study": args.study, "grid": args.grid, "random": args.random}}
    rep = run_ensemble(configs, samples, base, rate=args.rate, bang_bang=args.bang_bang,
                       smooth_bang_bang=args.smooth_bang_bang, shaper=args.shaper, shaper_modes=args.shaper_modes,
                       vibration_tolerance=args.vibration_tolerance, settle=args.settle, sample_dt=args.sample_dt,
                       sim_options=sim_options, percentiles=args.percentiles, output=args.output,
                       chunk_size=DEFAULT_CHUNK if args.chunk_size is None else args.chunk_size,
                       scheduler=args.scheduler, workers=args.workers,
                       restart=args.restart, progress=progress, figure=args.figure, inputs_doc=doc)
    args.exit_status = report_errors({**rep["summary"], "rows": rep["summary"]["members"]}, "ensemble")
    return rep if args.json else ensemble_text(rep)
