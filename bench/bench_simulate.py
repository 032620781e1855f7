"""Benchmark of the reduced-dynamics simulator (srms_core.simulate), one process.

Scenario: a 600 s loaded slew of the free-floating system (Section 5 payload), one
exact mode per link as polynomials (Section 6.2): the shoulder brake is released,
its rate servo flies 1 mrad/s for 480 s (27.5 deg), then 0; the brake is applied
at 540 s; free residual vibration to 600 s.

Runs, all on the same scenario and in the same process:

* ``ours``: polynomial shapes, precomputed shape integrals and mass-matrix
  expansion, elastic subspace truncated at 10 rad/s (fixed-interface modes),
  LSODA at rtol 1e-6 (goal: real-time factor >= 1000).
* ``ours, full model``: the same without truncation (stiff modes up to ~760 rad/s
  kept), DOP853 at rtol 1e-9 as the ROS node runs it; timed on the first 20 s.
* ``(a)``: the same model and integrator as ``ours``, but every right-hand-side
  call evaluates the exact trigonometric/hyperbolic mode shapes at Gauss points,
  recomputes the shape integrals and assembles M and h from the body-point
  Jacobians (no precomputation).
* ``(b)``: assumed modes, N clamped-free beam functions per link, same truncation
  and integrator; N doubled until the payload's elastic deflection is as accurate
  as ``ours`` (reference: exact shapes, 3 modes per link, rtol 1e-9; accuracy =
  the larger relative error of the peak and of the RMS deflection of G over the
  run; the phase-sensitive pointwise error is printed beside it).

Timed runs are repeated after ``Simulator.reset()`` (mode sets cached) and the best
of 3 is kept; the first run, which computes the exact modes of each configuration
it meets, is reported apart.  Prints wall times, real-time factors, their ratios,
tip-deflection errors and the peak memory (tracemalloc) of the ``ours`` run.
Run: ``python bench/bench_simulate.py [--duration S] [--json]``.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
import tracemalloc

import numpy as np

import srms_core
from srms_core.reduced import LinkIntegrals
from srms_core.simulate import Simulator

CUTOFF = 10.0          # rad/s, elastic truncation
FAST = dict(method="LSODA", rtol=1e-6, atol=1e-9, max_frequency=CUTOFF)
JOINT, RATE = 0, 1e-3
REPEATS = 3            # timed runs: best of 3 (the machine is shared)


def schedule(duration):
    """(time, action) events of the slew, scaled to ``duration`` (600 s nominal)."""
    f = duration / 600.0
    return [(0.0, lambda s: s.set_command(JOINT, "velocity", RATE)),
            (480.0 * f, lambda s: s.set_command(JOINT, "velocity", 0.0)),
            (540.0 * f, lambda s: (s.set_command(JOINT, "none"), s.set_locked(JOINT, True)))]


def run(sim, duration, sample_dt=1.0, t_stop=None):
    """Run the schedule to ``t_stop`` (default duration); returns (wall s, t, tip (n, 2))."""
    t_stop = duration if t_stop is None else t_stop
    events = schedule(duration)
    ts, tips = [0.0], [sim.state().tip_deflection[:2]]
    t0 = time.perf_counter()
    bounds = [e[0] for e in events[1:] if e[0] < t_stop] + [t_stop]
    events[0][1](sim)
    k = 1
    for b in bounds:
        n = int(round((b - sim.time) / sample_dt))
        samples = sim.time + sample_dt * np.arange(1, n + 1) if n > 0 else None
        out = sim.advance(b - sim.time, samples)
        for st in out or []:
            ts.append(st.t)
            tips.append(st.tip_deflection[:2])
        if k < len(events) and abs(events[k][0] - b) < 1e-9:
            events[k][1](sim)
            k += 1
    return time.perf_counter() - t0, np.array(ts), np.array(tips)


def warm(sim, duration):
    """Best wall time of REPEATS runs after reset() (mode sets cached)."""
    best = math.inf
    for _ in range(REPEATS):
        sim.reset()
        best = min(best, run(sim, duration)[0])
    return best


def released(arm):
    lk = list(arm.locked)
    lk[JOINT] = False
    return arm.with_configuration(locked=lk)


class PerCallQuadrature(Simulator):
    """(a): every RHS call evaluates the exact shapes at Gauss points, recomputes the
    shape integrals and assembles M, h from the body-point Jacobians."""

    n_gauss = 16

    def _functions(self):
        fun_fast, jac = super()._functions()
        m, nx, T, q0, C = self._model, self._nx, self._T, self._q0, self._C
        arm = m.arm
        shapes = m.basis.shapes            # the exact (trigonometric/hyperbolic) tangent shapes
        assert m.basis.source == "exact"
        links = ((arm.L1, arm.m1, arm.EI1), (arm.L2, arm.m2, arm.EI2))
        nb = m.layout.nb
        sl = slice(nb, nb + 3)
        lamheld = np.zeros(m.nq)
        lamheld[sl] = m.lam * self._held
        unlocked = ~np.asarray(self._locked)
        drives, sim = self.drives, self
        e_idx = [m.layout.eta1, m.layout.eta2]

        def fun(t, y):
            sim.n_rhs += 1
            x, xd = y[:nx], y[nx:]
            q, qd = q0 + T @ x, T @ xd
            ints = [LinkIntegrals.compute(sh, L, mb, EI, quadrature=self.n_gauss)
                    for sh, (L, mb, EI) in zip(shapes, links)]
            m.set_integrals(*ints)
            M, h = m.mass_and_bias_direct(q, qd)
            K = np.zeros((m.nq, m.nq))
            K[m.layout.theta, m.layout.theta] = m.lam
            for i, idx in enumerate(e_idx):
                K[np.ix_(idx, idx)] = ints[i].K
            f = lamheld - h - K @ q
            f[sl] += drives.torque(q[sl], qd[sl], unlocked)
            Mx, fx = T.T @ M @ T, T.T @ f
            if C is not None:
                fx -= C @ xd
            return np.concatenate((xd, np.linalg.solve(Mx, fx)))

        return fun, jac


def tip_error(t, tip, t_ref, tip_ref):
    """Accuracy of the predicted elastic deflection of G: the larger of the relative
    errors of its peak and of its RMS magnitude over the run (phase-insensitive)."""
    a, r = np.linalg.norm(tip, axis=1), np.linalg.norm(tip_ref, axis=1)
    peak = abs(a.max() / r.max() - 1)
    rms = abs(np.sqrt(np.mean(a**2)) / np.sqrt(np.mean(r**2)) - 1)
    return float(max(peak, rms))


def tip_error_pointwise(t, tip, t_ref, tip_ref):
    """max_t |d(t) - d_ref(t)| / max |d_ref| (phase-sensitive)."""
    ref = np.column_stack([np.interp(t, t_ref, tip_ref[:, i]) for i in range(2)])
    return float(np.max(np.linalg.norm(tip - ref, axis=1)) / np.max(np.linalg.norm(tip_ref, axis=1)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=600.0, help="simulated seconds (default 600)")
    ap.add_argument("--full-seconds", type=float, default=20.0, help="span timed for the untruncated model")
    ap.add_argument("--max-cf", type=int, default=24, help="largest clamped-free modes per link tried")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if not (math.isfinite(a.duration) and a.duration > 0):
        ap.error("--duration must be > 0")
    D = a.duration
    arm = released(srms_core.default_model().with_configuration(base="free"))
    res = {"scenario": {"duration_s": D, "joint": JOINT + 1, "rate_rad_s": RATE, "base": "free",
                        "joints_during_slew": arm.joints_label, "modes_per_link": 1, "truncation_rad_s": CUTOFF}}

    # reference: exact shapes, 3 modes per link, tight tolerance
    ref = Simulator(arm, 3, source="exact", method="LSODA", rtol=1e-9, atol=1e-12, max_frequency=CUTOFF)
    _, t_ref, tip_ref = run(ref, D)

    # ours: a cold run (the mode sets of the configurations visited are computed on
    # the way), then warm runs after reset() (cached; best of 3: the machine is shared)
    c0 = time.perf_counter()
    sim = Simulator(arm, 1, **FAST)
    w_setup = time.perf_counter() - c0
    w_cold, t, tip = run(sim, D)
    w_ours = warm(sim, D)
    e_ours = tip_error(t, tip, t_ref, tip_ref)
    tracemalloc.start()
    run(Simulator(arm, 1, **FAST), D)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    res["ours"] = {"wall_s": w_ours, "real_time_factor": D / w_ours, "rhs_calls": sim.n_rhs // (REPEATS + 1),
                   "setup_s": w_setup, "cold_wall_s": w_cold, "cold_real_time_factor": D / w_cold,
                   "tip_error_rel": e_ours, "tip_error_pointwise": tip_error_pointwise(t, tip, t_ref, tip_ref), "peak_memory_MiB": peak / 2**20,
                   "max_tip_deflection_m": float(np.max(np.linalg.norm(tip_ref, axis=1)))}

    # the same without truncation (the model as the ROS node runs it by default)
    full = Simulator(arm, 1)
    tf = min(a.full_seconds, D)
    w_full, _, _ = run(full, D, t_stop=tf)
    res["ours_full_model"] = {"simulated_s": tf, "wall_s": w_full, "real_time_factor": tf / w_full,
                              "method": "DOP853", "rtol": 1e-9, "rhs_calls": full.n_rhs}

    # (a) exact shapes at quadrature points in every RHS call
    simA = PerCallQuadrature(arm, 1, source="exact", **FAST)
    w_a, t_a, tip_a = run(simA, D)
    res["a_exact_shapes_per_call"] = {"wall_s": w_a, "real_time_factor": D / w_a, "rhs_calls": simA.n_rhs,
                                      "gauss_points": PerCallQuadrature.n_gauss,
                                      "tip_error_rel": tip_error(t_a, tip_a, t_ref, tip_ref),
                                      "slowdown_vs_ours": w_a / w_ours}

    # (b) clamped-free assumed modes of equal tip-deflection accuracy
    tried = []
    n = 1
    while n <= a.max_cf:
        simB = Simulator(arm, n, source="clamped-free", **FAST)
        _, t_b, tip_b = run(simB, D)
        w_b = warm(simB, D)
        e_b = tip_error(t_b, tip_b, t_ref, tip_ref)
        tried.append({"modes_per_link": n, "wall_s": w_b, "tip_error_rel": e_b, "rhs_calls": simB.n_rhs,
                      "tip_error_pointwise": tip_error_pointwise(t_b, tip_b, t_ref, tip_ref),
                      "fixed_interface_omega_rad_s": simB.truncation.omega.tolist()})
        if e_b <= e_ours:
            break
        n *= 2
    best = tried[-1]
    res["b_clamped_free"] = {"tried": tried, "equal_accuracy_reached": best["tip_error_rel"] <= e_ours,
                             "modes_per_link": best["modes_per_link"],
                             "slowdown_vs_ours": best["wall_s"] / w_ours}
    if a.json:
        print(json.dumps(res, indent=2))
        return res
    o = res["ours"]
    print(f"600 s-type slew scaled to {D:g} s: free base, shoulder rate 1 mrad/s, joints {arm.joints_label}, "
          f"brake at {0.9 * D:g} s")
    print(f"max elastic deflection of G (reference): {o['max_tip_deflection_m'] * 1e3:.2f} mm")
    print(f"ours, first run (incl. computing the exact modes of the configurations met): "
          f"{o['cold_wall_s']:.3f} s, RTF {o['cold_real_time_factor']:.0f}x; construction {o['setup_s']:.3f} s")
    print(f"ours   : {o['wall_s']:.3f} s wall, real-time factor {o['real_time_factor']:.0f}x "
          f"(goal >= 1000x), {o['rhs_calls']} RHS calls, tip error {o['tip_error_rel']:.2e} "
          f"(pointwise {o['tip_error_pointwise']:.2e}), "
          f"peak memory {o['peak_memory_MiB']:.2f} MiB")
    f = res["ours_full_model"]
    print(f"ours, full model (no truncation, DOP853 rtol 1e-9), first {f['simulated_s']:g} s: "
          f"real-time factor {f['real_time_factor']:.1f}x ({f['rhs_calls']} RHS calls)")
    r = res["a_exact_shapes_per_call"]
    print(f"(a) exact shapes at {r['gauss_points']} Gauss points per RHS call: {r['wall_s']:.3f} s wall, "
          f"RTF {r['real_time_factor']:.0f}x, {r['rhs_calls']} RHS calls, tip error {r['tip_error_rel']:.2e} "
          f"-> ours is {r['slowdown_vs_ours']:.1f}x faster")
    b = res["b_clamped_free"]
    for row in b["tried"]:
        print(f"(b) clamped-free, {row['modes_per_link']:2d} per link: tip error {row['tip_error_rel']:.2e} "
              f"(pointwise {row['tip_error_pointwise']:.2e}), "
              f"{row['wall_s']:.3f} s wall ({row['wall_s'] / w_ours:.1f}x ours)")
    if b["equal_accuracy_reached"]:
        print(f"(b) equal accuracy with {b['modes_per_link']} clamped-free modes per link: "
              f"ours is {b['slowdown_vs_ours']:.1f}x faster")
    else:
        print(f"(b) {b['modes_per_link']} clamped-free modes per link still less accurate than ours; "
              f"ours is >= {b['slowdown_vs_ours']:.1f}x faster")
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
