"""Generate the converged flexible-multibody reference histories in test/data/.

Each scenario of :data:`SCENARIOS` is integrated with the rigid-finite-element
model of ``test/multibody_reference.py`` with the HHT method: on two meshes
(``MESHES`` primary segments per link) at the step ``STEP`` and on the coarser
mesh at twice the step.  Both errors are second order (element length l^2,
step h^2) and independent to leading order, so the stored history is the
Richardson extrapolation in both,

    y = y(n2, h) + [y(n2, h) - y(n1, h)] / 3 + [y(n1, h) - y(n1, 2h)] / 3,

and the three runs are kept so that the tests can show the convergence.

Run (about 1.6 hours on one core, the free-base scenarios 29 min each): ``python test/make_reference.py [NAME ...]``.
The tests re-run a short, coarse version of each scenario and check it against
the stored data within the discretisation error recorded here.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

import multibody_reference as mr  # noqa: E402
from srms_core import default_model  # noqa: E402

DATA = Path(__file__).parent / "data"
MESHES = (32, 64)
STEP = 5e-4          # s, HHT step (rotor mode 23.1 rad/s: phase error ~1e-5 per radian)
ALPHA = -0.3
SAMPLE_DT = 0.005    # s

#: name -> (brakes, base, joint, torque profile (kind, peak N m, t_half s), duration s, static force N)
SCENARIOS = {
    "smooth_fixed": ((False, True, True), "fixed", 0, ("smooth", 200.0, 50.0), 150.0, None),
    "smooth_free": ((False, True, True), "free", 0, ("smooth", 200.0, 50.0), 150.0, None),
    "step_fixed": ((False, True, True), "fixed", 0, ("step", 200.0, 50.0), 150.0, None),
    "step_free": ((False, True, True), "free", 0, ("step", 200.0, 50.0), 150.0, None),
    "large_fixed": ((False, True, True), "fixed", 0, ("step", 2000.0, 60.0), 160.0, None),
    "free_vibration": ((True, True, True), "fixed", None, None, 60.0, (20.0, 20.0)),
}


def profile(spec):
    if spec is None:
        return None
    kind, peak, t_half = spec
    return (mr.smooth_bang_bang if kind == "smooth" else mr.step_bang_bang)(peak, t_half)


def run(name, n, step, duration=None):
    locked, base, joint, prof, dur, force = SCENARIOS[name]
    arm = default_model().with_configuration(locked=locked, base=base)
    return mr.simulate(arm, n, dur if duration is None else duration, SAMPLE_DT, joint=joint,
                       torque=profile(prof), force=force, method="hht", step=step, alpha=ALPHA)


def generate(name):
    t0 = time.perf_counter()
    r1, r2 = (run(name, n, STEP) for n in MESHES)
    r1h = run(name, MESHES[0], 2 * STEP)

    def best(key):
        a, b, c = getattr(r1, key), getattr(r2, key), getattr(r1h, key)
        return b + (b - a) / 3.0 + (a - c) / 3.0

    defl = best("deflection")
    peak = float(np.max(np.linalg.norm(defl, axis=1)))
    meta = {"scenario": name, "spec": repr(SCENARIOS[name]), "meshes": MESHES, "step_s": STEP, "alpha": ALPHA,
            "sample_dt_s": SAMPLE_DT, "peak_m": peak,
            "mesh_correction_max_m": float(np.max(np.abs(r2.deflection - r1.deflection)) / 3.0),
            "step_correction_max_m": float(np.max(np.abs(r1.deflection - r1h.deflection)) / 3.0),
            "wall_s": time.perf_counter() - t0}
    np.savez_compressed(DATA / f"reference_{name}.npz", t=r2.t, deflection=defl,
                        deflection_n1=r1.deflection, deflection_n2=r2.deflection,
                        deflection_n1_2h=r1h.deflection, meta=json.dumps(meta))
    print(json.dumps(meta), flush=True)


if __name__ == "__main__":
    DATA.mkdir(exist_ok=True)
    for name in sys.argv[1:] or SCENARIOS:
        generate(name)
