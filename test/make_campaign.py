"""Generate the seeded randomised mode-resolution campaign (test/data/campaign.npz).

Cases (seed :data:`SEED`, :func:`cases`): base fixed or free; theta1, theta2, theta3 uniform
in [-150, 150] deg; one joint driven alone or two joints together (the others locked);
inputs step-torque bang-bang, smooth 1-cos bang-bang (``SmoothBangBang``) or a rate servo
on a trapezoidal rate command (the simulator's 'velocity' drive, tau = Kv (rate_cmd -
theta_dot)), then coasting.

Reference: the independent rigid-finite-element chain of ``test/multibody_reference.py``
(its mass matrix, forces and tangents; no srms_core code but the parameter container),
integrated here with the same HHT-alpha method as its ``simulate`` extended to torques on
several joints and to the rate servo (its damping Kv in the Newton matrix).  Each case runs
on the meshes MESHES at STEP and on the coarse mesh at 2 STEP; the stored history is the
Richardson extrapolation in both (as test/make_reference.py), and the three runs are kept so
the test shows each case's own convergence.

Run: ``python test/make_campaign.py [CASE ...]`` (25-40 s a case on one core; the stored
file holds the 30-case draw; cases given on the command line are regenerated, the others kept).
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg

sys.path.insert(0, str(Path(__file__).parent))

import multibody_reference as mr  # noqa: E402
from srms_core import default_model  # noqa: E402
from srms_core.reduced.joints import DriveParams  # noqa: E402

DATA = Path(__file__).parent / "data"
OUT = DATA / "campaign.npz"
SEED = 20261224
N_CASES = 30
MESHES = (16, 32)
STEP = 5e-4          # s (the 34-42 rad/s rotor modes: HHT phase error (w h)^2 / 12 ~ 3e-5 per radian)
ALPHA = -0.3
SAMPLE_DT = 0.01     # s
KINDS = ("step", "smooth", "rate")


def cases(seed: int = SEED, n: int = N_CASES) -> list[dict]:
    """The campaign's case specifications (JSON-ready), drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        base = ("fixed", "free")[i % 2]
        theta = [float(round(x, 1)) for x in rng.uniform(-150.0, 150.0, 3)]
        kind = KINDS[(i // 2) % 3]
        joints = sorted(rng.choice(3, size=1 + int(rng.random() < 0.4), replace=False).tolist())
        drives = []
        for j in joints:
            if kind == "rate":
                rate = float(round(rng.uniform(4e-4, 1.2e-3) * rng.choice([-1, 1]) * (1.0, 1.5, 3.0)[j], 6))
                drives.append([j, "rate", rate, float(round(rng.uniform(2.5, 3.5), 2)),
                               float(round(rng.uniform(0.5, 2.0), 2))])
            else:
                peak = float(round(rng.uniform(100.0, 400.0) * rng.choice([-1, 1]) * (1.0, 0.6, 0.25)[j], 1))
                drives.append([j, kind, peak, float(round(rng.uniform(1.5, 3.0), 2))])
        busy = max(2 * d[3] + d[4] if d[1] == "rate" else 2 * d[3] for d in drives)
        out.append({"case": i, "base": base, "theta_deg": theta, "drives": drives,
                    "duration": float(math.ceil(busy + 2.0))})
    return out


def arm_of(case):
    driven = {d[0] for d in case["drives"]}
    return default_model().with_configuration(locked=tuple(j not in driven for j in range(3)),
                                              base=case["base"], theta_deg=case["theta_deg"])


def rate_table(rate, t_ramp, t_hold):
    """(times, values) of the trapezoidal rate command [s, rad/s]."""
    return [0.0, t_ramp, t_ramp + t_hold, 2 * t_ramp + t_hold], [0.0, rate, rate, 0.0]


def _torques(case, params):
    """tau(t, rdot) -> (tau (3,), dtau/drdot (3,)) of the case's drives."""
    kv = np.asarray(params.rate_gain, float)
    fns = []
    for d in case["drives"]:
        j, kind = d[0], d[1]
        if kind == "rate":
            tt, vv = rate_table(*d[2:5])
            fns.append((j, "rate", lambda t, tt=tt, vv=vv: float(np.interp(t, tt, vv))))
        else:
            f = (mr.step_bang_bang if kind == "step" else mr.smooth_bang_bang)(d[2], d[3])
            fns.append((j, "effort", f))

    def tau(t, rd):
        out, slope = np.zeros(3), np.zeros(3)
        for j, kind, f in fns:
            if kind == "rate":
                out[j], slope[j] = kv[j] * (f(t) - rd[j]), -kv[j]
            else:
                out[j] = f(t)
        return out, slope
    return tau


def hht(arm, n, case, step, alpha=ALPHA, sample_dt=SAMPLE_DT):
    """HHT-alpha on the chain (as multibody_reference._hht) with the case's joint torques.
    Returns (t (k,), payload deflection (k, 2), largest |drive torque| (3,))."""
    ch = mr.Chain(arm, n)
    nq, qh = ch.nq, ch.q_held
    G = np.zeros((3, nq))
    G[:, ch.off:] = ch.Gj
    tau = _torques(case, DriveParams())
    gam, bet = 0.5 - alpha, 0.25 * (1.0 - alpha) ** 2
    ts = np.arange(0.0, case["duration"] + 0.5 * sample_dt, sample_dt)
    nsub = max(1, int(round(sample_dt / step)))
    h = sample_dt / nsub

    def forces(q, v, dq, t):
        tq, sl = tau(t, G @ v)
        return -ch.bias(q, v) - ch.K @ dq + G.T @ tq, tq, sl

    dq, v = np.zeros(nq), np.zeros(nq)
    q = qh + dq
    F0, tq, _ = forces(q, v, dq, 0.0)
    F0 = -F0
    a = np.linalg.solve(ch.mass_matrix(q), -F0)
    t = 0.0
    defl = [ch.payload_deflection(q)]
    tmax = np.abs(tq)
    lu = None
    for _k in range(1, len(ts)):
        for _ in range(nsub):
            t1 = t + h
            a1 = a.copy()
            prev = math.inf
            for it in range(40):
                dq1 = dq + h * v + h * h * ((0.5 - bet) * a + bet * a1)
                v1 = v + h * ((1.0 - gam) * a + gam * a1)
                q1 = qh + dq1
                M = ch.mass_matrix(q1)
                F1, tq, sl = forces(q1, v1, dq1, t1)
                F1 = -F1
                R = M @ a1 + (1.0 + alpha) * F1 - alpha * F0
                if lu is None:
                    KM, Kin, Cin = ch.tangent_parts(q1, v1, a1)
                    Cs = G.T @ (-sl[:, None] * G)
                    S = (M + (1.0 + alpha) * (gam * h * (Cin + Cs) + bet * h * h * (Kin + ch.K))
                         + bet * h * h * KM)
                    lu = scipy.linalg.lu_factor(S)
                da = scipy.linalg.lu_solve(lu, -R)
                a1 += da
                size = np.max(np.abs(da)) * h * h
                if size <= 1e-13 * max(1.0, np.max(np.abs(dq1))) and it > 0:
                    break
                if it >= 2 and size > 0.1 * prev:
                    lu = None
                prev = size
            else:
                raise RuntimeError(f"HHT Newton did not converge at t = {t1:g} s")
            dq, v, a, F0, t = dq1, v1, a1, F1, t1
            tmax = np.maximum(tmax, np.abs(tq))
        defl.append(ch.payload_deflection(qh + dq))
    return ts, np.array(defl), tmax


def generate(case):
    t0 = time.perf_counter()
    arm = arm_of(case)
    t, d1, tm = hht(arm, MESHES[0], case, STEP)
    _, d2, _ = hht(arm, MESHES[1], case, STEP)
    _, d1h, _ = hht(arm, MESHES[0], case, 2 * STEP)
    limit = 0.9 * np.asarray(DriveParams().torque_limit, float)
    if np.any(tm > limit):
        raise RuntimeError(f"case {case['case']}: drive torque {tm} beyond the servo's linear range")
    best = d2 + (d2 - d1) / 3.0 + (d1 - d1h) / 3.0
    peak = float(np.max(np.linalg.norm(best, axis=1)))
    case = dict(case, peak_m=peak, max_torque_Nm=tm.tolist(),
                mesh_correction_max_m=float(np.max(np.abs(d2 - d1)) / 3.0),
                step_correction_max_m=float(np.max(np.abs(d1 - d1h)) / 3.0),
                wall_s=time.perf_counter() - t0)
    print(json.dumps(case), flush=True)
    return t, best, d1, d2, d1h, case


def main(indices=None):
    DATA.mkdir(exist_ok=True)
    specs = cases()
    arrays, metas = {}, []
    if OUT.exists():                    # keep the stored cases not regenerated now
        with np.load(OUT) as old:
            metas = [c for c in json.loads(str(old["meta"]))["cases"] if not indices or c["case"] not in indices]
            keep = {f"c{c['case']:02d}" for c in metas}
            arrays = {k: old[k] for k in old.files if k[:3] in keep}
    for c in specs:
        if indices and c["case"] not in indices:
            continue
        t, best, d1, d2, d1h, meta = generate(c)
        k = f"c{c['case']:02d}"
        arrays[f"{k}_t"] = t
        arrays[f"{k}_deflection"] = best
        arrays[f"{k}_n1"], arrays[f"{k}_n2"], arrays[f"{k}_n1_2h"] = d1, d2, d1h
        metas = sorted(metas + [meta], key=lambda c: c["case"])
        tmp = OUT.with_name(OUT.stem + ".tmp.npz")     # written whole, then renamed (readers see one file)
        np.savez_compressed(tmp, meta=json.dumps({"seed": SEED, "meshes": MESHES, "step_s": STEP, "alpha": ALPHA,
                                                  "sample_dt_s": SAMPLE_DT, "cases": metas}), **arrays)
        tmp.replace(OUT)


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or None)
