"""Simulation cost of srms against Exudyn at matched accuracy (issue 19), ratios in one run.

The flexible-multibody code a user would pick instead of srms is Exudyn (1.13.6, setup.py's
``bench`` extra; without it this benchmark prints one line and exits 0).  The Exudyn model
(bench/exudyn_arm.py) is the same arm as the stored reference's rigid-finite-element chain,
built from Exudyn's items; its deflection converges to the stored reference at second order
in the segment length (the survey below prints the table).

Scenarios: the stored fixed-base shoulder slews of test/data/ (reference_smooth_fixed.npz:
200 N m 1-cos bang-bang, 50 s / 50 s; reference_step_fixed.npz: 200 N m step bang-bang),
150 s each, the payload-centre deflection on the reference's 30 001 sample times (5 ms).
Error: RMS |deflection - reference| / peak |reference| (test/deflection_history.errors).

1. **Survey**: every candidate setting of each code once (Exudyn: segments per link and step;
   srms: its tolerances and cut-off), error and cost.
2. **Matched accuracy**: for each level, the cheapest setting of each code whose error is at
   most the level, then the two timed alternately (``--repeats``, best of) and the ratio.

Cost: in-process, the model build excluded (Exudyn: ``ExudynArm`` with ``mbs.Assemble``;
srms: ``Simulator(...)`` and its profile); timed: the integration over 150 s and the
deflection history on the 30 001 sample times (Exudyn: ``SolveDynamic`` with its sensors;
srms: ``advance`` and the states' readout).  srms's integration alone (``advance`` without
samples) is also timed, to show where its time goes: the difference, per sample, is the
cost of the 30 001 states (readout and the steps' stops at the sample times).  Run:
``python bench/bench_exudyn.py [--scenario NAME ...] [--repeats N] [--tree] [--json]``.
"""
from __future__ import annotations

import argparse
import ast
import importlib.util
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Exudyn settings tried: (segments per link, step [s]); the step divides the 5 ms sample period
EXUDYN = {"smooth_fixed": [(4, 5e-3), (8, 5e-3), (16, 5e-3), (24, 2.5e-3), (32, 5e-3), (32, 2.5e-3)],
          "step_fixed": [(8, 2.5e-3), (16, 2.5e-3), (16, 1.25e-3), (32, 1.25e-3), (32, 6.25e-4), (64, 6.25e-4)]}
#: srms settings tried (Simulator keywords; {} the defaults)
SRMS = {"smooth_fixed": [{"rtol": 1e-3}, {"rtol": 1e-4}, {"rtol": 1e-5}, {}, {"rtol": 1e-7}],
        "step_fixed": [{}, {"rtol": 1e-7}, {"max_frequency": 200.0}]}
#: accuracy levels (RMS error / peak): the issue's two, and for the step slew, whose stored
#: reference carries Richardson corrections of 2.5e-3 (mesh) and 5.2e-3 (step) RMS of the peak,
#: also 2e-2 (near srms's defaults) and 5e-3 (near its best, at the edge of what that
#: reference can judge)
LEVELS = {"smooth_fixed": (3e-4, 3e-5), "step_fixed": (3e-4, 3e-5, 2e-2, 5e-3)}


def _scenario(name):
    import numpy as np
    d = np.load(ROOT / "test" / "data" / f"reference_{name}.npz")
    meta = json.loads(str(d["meta"]))
    locked, base, joint, (kind, peak, t_half), duration, force = ast.literal_eval(meta["spec"])
    assert joint == 0 and base == "fixed" and force is None, meta["spec"]
    return d["t"], d["deflection"], locked, kind, peak, t_half, duration


class Case:
    """One scenario: the runs of both codes (each returns its deflection history)."""

    def __init__(self, name):
        import numpy as np
        import srms_core
        sys.path[:0] = [str(ROOT / "test"), str(ROOT / "bench")]
        import multibody_reference as mr
        from srms_core.reduced.profiles import SmoothBangBang, StepBangBang
        self.np, self.name = np, name
        self.t, self.ref, locked, kind, peak, t_half, self.duration = _scenario(name)
        self.arm = srms_core.default_model().with_configuration(locked=locked, base="fixed")
        self.torque = (mr.smooth_bang_bang if kind == "smooth" else mr.step_bang_bang)(peak, t_half)
        self.profile = (SmoothBangBang if kind == "smooth" else StepBangBang)(peak, t_half)

    def error(self, d):
        from deflection_history import errors
        return errors(self.ref, d)[1]

    def exudyn(self, n, h, tree=False):
        """(wall [s], deflection) of one Exudyn run (model build excluded); ``tree``: the
        minimal-coordinate formulation (``ObjectKinematicTree``)."""
        import exudyn
        import exudyn_arm
        model = (exudyn_arm.ExudynTreeArm if tree else exudyn_arm.ExudynArm)(self.arm, n, self.torque)
        t0 = time.perf_counter()
        try:
            t, d = model.simulate(self.duration, h, float(self.t[1] - self.t[0]))
        except exudyn.SolverError:
            return time.perf_counter() - t0, None
        w = time.perf_counter() - t0
        assert self.np.allclose(t, self.t, atol=1e-9), "Exudyn's sample times differ from the reference's"
        return w, d

    def warm(self):
        from srms_core.sim.simulator import Simulator
        sim = Simulator(self.arm)
        sim.set_profile(0, "effort", self.profile)
        sim.advance(1.0, self.t[1:201])

    def srms(self, kw, samples=True):
        """(wall [s], deflection or None) of one srms run (Simulator build excluded)."""
        from srms_core.sim.simulator import Simulator
        from deflection_history import deflection_history
        sim = Simulator(self.arm, **kw)
        sim.set_profile(0, "effort", self.profile)
        t0 = time.perf_counter()
        if samples:
            d = deflection_history(sim, self.t)
        else:
            sim.advance(float(self.t[-1]))
            d = None
        w = time.perf_counter() - t0
        self.last_stats = sim.statistics()
        return w, d


def survey(case):
    rows = []
    for n, h in EXUDYN[case.name]:
        w, d = case.exudyn(n, h)
        rows.append({"code": "exudyn", "setting": {"segments_per_link": n, "step_s": h}, "wall_s": w,
                     "rms_error": math.inf if d is None else case.error(d)})
        print(f"  exudyn n={n:2d} h={h * 1e3:5.2f} ms: error {rows[-1]['rms_error']:.2e}, {w:6.2f} s", flush=True)
    case.warm()                                            # srms's compiled kernels and caches
    for kw in SRMS[case.name]:
        w, d = case.srms(kw)
        rows.append({"code": "srms", "setting": kw, "wall_s": w, "rms_error": case.error(d),
                     "steps": case.last_stats["steps"]})
        print(f"  srms {json.dumps(kw) if kw else 'defaults':24s}: error {rows[-1]['rms_error']:.2e}, {w:6.2f} s, "
              f"{case.last_stats['steps']} steps", flush=True)
    return rows


def matched(case, rows, repeats, tree=False):
    out = []
    for level in LEVELS[case.name]:
        pick = {}
        for code in ("exudyn", "srms"):
            ok = [r for r in rows if r["code"] == code and r["rms_error"] <= level]
            pick[code] = min(ok, key=lambda r: r["wall_s"]) if ok else None
        res = {"level": level, "exudyn": pick["exudyn"], "srms": pick["srms"]}
        if pick["exudyn"] and pick["srms"]:
            ex, kw = pick["exudyn"]["setting"], pick["srms"]["setting"]
            we, ws, wi, wt = [], [], [], []
            for _ in range(repeats):                      # alternated: the machine is shared
                we.append(case.exudyn(ex["segments_per_link"], ex["step_s"])[0])
                if tree:
                    w, d = case.exudyn(ex["segments_per_link"], ex["step_s"], tree=True)
                    wt.append(w)
                    res["tree_rms_error"] = math.inf if d is None else case.error(d)
                ws.append(case.srms(kw)[0])
                wi.append(case.srms(kw, samples=False)[0])
            steps = case.last_stats["steps"]
            res.update(exudyn_wall_s=min(we), srms_wall_s=min(ws), srms_integration_s=min(wi),
                       srms_steps=steps, ratio=min(we) / min(ws), ratio_integration=min(we) / min(wi),
                       srms_us_per_step=min(wi) / steps * 1e6,
                       srms_sampling_us_per_sample=(min(ws) - min(wi)) / (len(case.t) - 1) * 1e6)
            if tree:
                res.update(tree_wall_s=min(wt), tree_ratio=min(wt) / min(ws))
        out.append(res)
    return out


def _describe(r):
    if r is None:
        return "not reached"
    s = r["setting"]
    if r["code"] == "exudyn":
        return f"n={s['segments_per_link']}, h={s['step_s'] * 1e3:g} ms ({r['rms_error']:.1e})"
    return f"{json.dumps(s) if s else 'defaults'} ({r['rms_error']:.1e})"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", nargs="*", default=list(EXUDYN), choices=list(EXUDYN))
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--tree", action="store_true",
                    help="also time Exudyn's minimal-coordinate formulation (ObjectKinematicTree) at each match")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if importlib.util.find_spec("exudyn") is None:
        print("bench_exudyn: exudyn is not installed (pip install exudyn==1.13.6, setup.py's bench extra): skipped")
        return 0
    import exudyn
    res = {"exudyn_version": exudyn.__version__}
    for name in a.scenario:
        case = Case(name)
        print(f"{name}: survey (RMS error / peak, cost of 150 s in-process, build excluded)", flush=True)
        rows = survey(case)
        res[name] = {"survey": rows, "matched": matched(case, rows, a.repeats, a.tree)}
        print(f"{name}: matched accuracy, best of {a.repeats} alternated", flush=True)
        for m in res[name]["matched"]:
            line = f"  level {m['level']:.0e}: exudyn {_describe(m['exudyn'])}, srms {_describe(m['srms'])}"
            if "ratio" in m:
                line += (f"; {m['exudyn_wall_s']:.2f} s / {m['srms_wall_s']:.2f} s = {m['ratio']:.1f}x (goal >= 10); "
                         f"srms integration alone {m['srms_integration_s']:.2f} s ({m['ratio_integration']:.0f}x, "
                         f"{m['srms_steps']} steps, {m['srms_us_per_step']:.0f} us/step), sampling "
                         f"{m['srms_sampling_us_per_sample']:.0f} us/sample")
            if "tree_ratio" in m:
                line += (f"; Exudyn kinematic tree {m['tree_wall_s']:.2f} s ({m['tree_ratio']:.1f}x, error "
                         f"{m['tree_rms_error']:.1e})")
            print(line, flush=True)
    if a.json:
        print(json.dumps(res, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
