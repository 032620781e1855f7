"""Shaped slews verified in the independent flexible-multibody reference (issue 20).

The stored data (test/data/shaping_reference.npz, made by test/make_shaping_reference.py):
for three rest-to-rest torque slews the shaped command file written by ``srms shape --output``,
replayed in the rigid-finite-element chain of test/multibody_reference.py, and the unshaped
move, on meshes of 16 and 32 segments per link (Richardson-extrapolated in mesh and step).

(a) the shaper works in the independent model: the reference's residual with the shaped
    command is <= 5 % of its unshaped residual for the same move;
(b) srms (the same command file through ``Simulator.set_profile``, defaults) agrees with the
    reference: residuals and deflection histories.
Achieved figures in the comments and in docs/shaping.md.
"""
import functools
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from srms_core.reduced.profiles import SmoothBangBang, StepBangBang, Table
from srms_core.sim.simulator import Simulator

sys.path.insert(0, str(Path(__file__).parent))
import make_shaping_reference as gen  # noqa: E402
from deflection_history import deflection_history  # noqa: E402

D = np.load(gen.OUT)
META = json.loads(str(D["meta"]))
CASES = sorted(gen.CASES)


@functools.lru_cache(maxsize=None)
def _srms(case, kind):
    """srms's deflection (n, 2) on the stored sample times, driven by the stored command table
    (shaped) or the base bang-bang profile (unshaped)."""
    t = D[f"{case}/t"]
    j = gen.CASES[case][3] - 1
    if kind == "shaped":
        prof = Table(D[f"{case}/cmd_t"], D[f"{case}/cmd_v"])
    else:
        k, peak, t_half = gen.CASES[case][4]
        prof = (SmoothBangBang if k == "smooth" else StepBangBang)(peak, t_half)
    sim = Simulator(gen.arm_of(case))
    sim.set_profile(j, "effort", prof)
    return deflection_history(sim, t)


def _residual(case, defl):
    info = META["cases"][case]
    return gen.residual(D[f"{case}/t"], defl, info["t0_s"], info["window_s"])


@pytest.mark.parametrize("case", CASES)
def test_the_shaper_works_in_the_reference(case):
    info = META["cases"][case]
    # the ratios from the stored histories (the metadata's copies must be them)
    ratio = {k: _residual(case, D[f"{case}/shaped_{k}"]) / _residual(case, D[f"{case}/unshaped_{k}"])
             for k in ("best", "n1", "n2")}
    for k, r in ratio.items():
        assert r == pytest.approx(info[f"ratio_{k}"], rel=1e-12)
    # achieved (extrapolated): 1.1e-6, 4.2e-3 (elbow step ZV), 4.5e-5 (free base); docs/shaping.md;
    # on each mesh alone too: the mesh and step corrections do not change the verdict
    assert all(r <= 0.05 for r in ratio.values()), ratio


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("kind", ["unshaped", "shaped"])
def test_srms_agrees_with_the_reference(case, kind):
    ref = D[f"{case}/{kind}_best"]
    got = _srms(case, kind)
    peak_ref = np.linalg.norm(ref, axis=1).max()
    rms = math.sqrt(np.mean(np.sum((got - ref) ** 2, axis=1))) / peak_ref
    r_ref, r_got = _residual(case, ref), _residual(case, got)
    print(f"\n{case} {kind}: history RMS error {rms:.2e} of the peak, residual srms {r_got:.3e} m, "
          f"reference {r_ref:.3e} m")
    assert rms <= 0.01, rms      # achieved: <= 4.2e-3 (elbow step), <= 5.6e-4 (smooth)
    if kind == "unshaped":
        assert r_got == pytest.approx(r_ref, rel=0.05)
    else:   # a residual that is a few % of the unshaped one: compared on the unshaped scale
        un = _residual(case, D[f"{case}/unshaped_best"])
        assert abs(r_got - r_ref) <= 0.01 * un, (r_got, r_ref, un)
        assert r_got / _residual(case, _srms(case, "unshaped")) <= 0.05


def test_stored_reference_is_what_its_code_computes():
    """The stored command table is what ``srms shape --output`` writes now, and a short rerun of
    the reference on the coarse mesh equals the stored history; the stored extrapolation and
    residuals are what they say."""
    case = CASES[0]
    with tempfile.TemporaryDirectory() as tmp:
        rep, cmds = gen.shaped_command(case, tmp)
    _, table = cmds[gen.CASES[case][3] - 1]
    assert np.array_equal(table.t, D[f"{case}/cmd_t"]) and np.array_equal(table.v, D[f"{case}/cmd_v"])
    assert gen.timing(case, rep)[0] == pytest.approx(META["cases"][case]["t0_s"], rel=1e-12)
    run = gen.reference_run(case, table, META["meshes"][0], META["step_s"], 2.0)
    n = len(run.t)
    assert np.max(np.abs(run.deflection - D[f"{case}/shaped_n1"][:n])) <= 1e-12
    for case in CASES:
        info = META["cases"][case]
        for kind in ("shaped", "unshaped"):
            a, b, c = (D[f"{case}/{kind}_{k}"] for k in ("n1", "n2", "n1_2h"))
            assert np.allclose(D[f"{case}/{kind}_best"], b + (b - a) / 3 + (a - c) / 3, rtol=0, atol=1e-15)
            assert _residual(case, D[f"{case}/{kind}_best"]) == pytest.approx(info[f"residual_{kind}_best_m"],
                                                                            rel=1e-12)
