"""Certified numerics (issue 12): results over extreme parameters are right or flagged.

References: an independent rigid-link model (test/rigid_reference.py), closed forms of
a rigid bar's inertia, congruence of the coordinate variants, and the checks of
test/certify_sweep.py (generalised mass, Rayleigh quotient, monotonicity, count step)
over random parameter sets. The full 2000-case sweeps run in bench/bench_certify.py.
"""
import subprocess
import sys

import numpy as np
import pytest

from certify_sweep import check_case, realistic_case, wide_case, STIFFNESSES, MASSES
from rigid_reference import rigid_frequencies
from srms_core.exact import beam
from srms_core import default_model
from srms_core.exact.system_matrix import FullModel
from srms_core.exact.certify import VARIANTS, Counter, NumericalError, domain_warnings
from srms_core.exact.eigen import frequencies, mode_count
from srms_core.modes.shapes import compute_modes

RIGID_CONFIGS = [{}, {"base": "free"}, {"theta_deg": (30.0, 120.0, -60.0)},
                 {"locked": (True, True, False), "theta_deg": (60.0, 45.0, 90.0)},
                 {"theta_deg": (90.0, -180.0, 0.0)}]
EIS = [1e12, 1e14, 1e16, 1e18, 1e20, 1e22, 1e24, 1e26, 1e28, 1e30]


def _rigid_error(arm):
    spec = frequencies(arm, 3)
    ref = rigid_frequencies(arm)
    k = len(spec.near_zero)
    return spec, spec.omega[:len(ref) - k] / ref[k:] - 1.0


@pytest.mark.parametrize("cfg", RIGID_CONFIGS, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()) or "default")
def test_rigid_link_limit(arm, cfg):
    """EI -> inf on both links: each frequency tends to the rigid-link model's as c / EI.

    e(EI) = omega / omega_rigid - 1 for the first frequencies. Asserted: (a) from EI 1e12
    to 1e30 e follows its 1/EI law, |e(EI) - e(1e14) 1e14 / EI| <= 3e-11 (achieved
    1.3e-11; before the coordinate variants 3e-4 at 1e18 and O(1) at 1e25), except
    2e-9 at EI 1e12 where the physical 1/EI^2 term is 1.1e-9; (b) from 1e14 on, within
    1e-6 of the rigid reference itself (the physical 1/EI difference is 2.2e-6 at EI
    1e12 with the shipped data set, 2.2e-8 at 1e14)."""
    base = arm.with_configuration(**cfg)
    errs = {}
    for ei in EIS:
        spec, e = _rigid_error(base.with_values({"link1.flexural_rigidity": ei, "link2.flexural_rigidity": ei}))
        if spec.count_checked:
            errs[ei] = e
    assert set(errs) == set(EIS)  # nothing flagged here: all inside the certified domain
    for ei, e in errs.items():
        assert np.max(np.abs(e - errs[1e14] * 1e14 / ei)) <= (2e-9 if ei < 1e14 else 3e-11), (ei, e)
        if ei >= 1e14:
            assert np.max(np.abs(e)) <= 1e-6, (ei, e)


def test_silent_garbage_of_the_issue_is_now_flagged_or_right(arm):
    # EI1 = 1e300 gave omega_1 = 0.0 with count_checked true: outside the domain now
    s = frequencies(arm.with_values({"link1.flexural_rigidity": 1e300}), 3)
    assert not s.count_checked and any("link1.flexural_rigidity" in w for w in s.warnings)
    # EI = 1e-8 gave two flexible frequencies of exactly 0.0
    s = frequencies(arm.with_values({"link1.flexural_rigidity": 1e-8, "link2.flexural_rigidity": 1e-8}), 3)
    assert not s.count_checked and any("below 1e-06 rad/s" in w for w in s.warnings)
    # a 1e15 kg payload gave omega_1 = 0.0
    s = frequencies(arm.with_values({"payload.mass": 1e15}), 3)
    assert not s.count_checked and any("payload.mass" in w for w in s.warnings)
    # EI = 1e18: frequencies and modes agreed only to 1e-5, orthogonality 7e-5
    stiff = arm.with_values({"link1.flexural_rigidity": 1e18, "link2.flexural_rigidity": 1e18})
    s, ms = frequencies(stiff, 3), compute_modes(stiff, 3)
    assert s.count_checked and ms.count_checked
    assert np.allclose(ms.omega, s.omega, rtol=2e-15, atol=0)  # achieved: identical
    assert ms.orthogonality() <= 1e-12  # achieved 2e-15


def test_count_is_monotone_and_non_negative_in_the_minimal_example(arm):
    """EI1 3e10, L1 0.03 m, EI2 1.8e9: the count was -1 at 0.27 rad/s and alternated
    0/1 between 0.30 and 0.35 rad/s (J0 of the stiff link lost to rounding)."""
    case = arm.with_values({"link1.flexural_rigidity": 3e10, "link1.length": 0.03,
                            "link2.flexural_rigidity": 1.8e9})
    grid = np.linspace(0.25, 0.36, 45)
    counts = [mode_count(case, w) for w in grid]
    assert min(counts) >= 0 and all(np.diff(counts) >= 0) and counts[-1] == 1
    assert beam.clamped_count(0.27, 0.03, 2.7, 3e10) == 0
    s = frequencies(case, 3)
    assert s.count_checked and 0.25 < s.omega[0] < 0.36
    # and it is where the (now monotone) count steps, within 1e-8 of it (achieved: between
    # 1e-9 and 1e-8 above it: the conditioning of the 3 cm link of EI 3e10)
    k = len(s.near_zero)
    assert mode_count(case, s.omega[0] * (1 - 1e-8)) == k and mode_count(case, s.omega[0] * (1 + 1e-8)) == k + 1


def test_overflow_is_a_clear_error_naming_the_parameter(arm, tmp_path):
    with pytest.raises(NumericalError, match="link1.length"):
        frequencies(arm.with_values({"link1.length": 1e300}), 3)
    p = tmp_path / "huge.yaml"
    p.write_text(arm.with_values({"link1.length": 1e300}).to_yaml())
    r = subprocess.run([sys.executable, "-m", "srms_core", "frequencies", "--params", str(p)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert "link1.length" in r.stderr and "overflow" in r.stderr


def test_time_bound_is_a_clear_error(arm):
    with pytest.raises(NumericalError, match="time limit of 0.05 s"):
        frequencies(arm, 200, time_limit=0.05)


def test_domain_warnings_name_each_parameter_outside(arm):
    assert domain_warnings(arm) == []
    w = domain_warnings(arm.with_values({"joints.locked_stiffness": (1e6, 1e13, 1e6), "link2.length": 5e-3}))
    assert len(w) == 2 and w[0].startswith("link2.length = 0.005") and w[1].startswith("joints.locked_stiffness[1]")


def test_split_member_keeps_the_rigid_inertia_of_a_stiff_link():
    """The rigid-motion block of the member on [v(0), L v'(0), w, L d] is the bar's
    inertia -nu^4 [[1, 1/2], [1/2, 1/3]] (1/2 m int (v0 + x psi0)^2 dx) to O(nu^8),
    for any stiffness; from P^T (F B^-1) P it is lost to rounding below nu ~ 1e-3."""
    exact = -np.array([[1.0, 0.5], [0.5, 1.0 / 3.0]])
    for nu in (1e-6, 1e-3, 1e-2):
        rr = beam.split_stiffness_hat(nu)[:2, :2] / nu**4
        assert np.max(np.abs(rr - exact)) <= 20 * nu**4 + 1e-14  # O(nu^4) term: 13.9 nu^4; rounding 2e-16
    for nu in (0.3, 1.0, 1.9, 2.5, 8.0):  # the same matrix as the closed form where both are accurate
        B, F = beam._end_matrices(nu)
        ref = beam.P_HAT.T @ np.linalg.solve(B.T, F.T).T @ beam.P_HAT
        assert np.max(np.abs(beam.split_stiffness_hat(nu) - ref)) <= 1e-13 * np.max(np.abs(ref))


def test_coordinate_variants_are_congruent(arm):
    """Every variant's D equals G^T D_q G (the documented coordinates) to rounding."""
    case = arm.with_configuration(locked=(True, False, True), base="free", theta_deg=(30.0, 40.0, 50.0))
    ref = FullModel(case)
    for w in (0.3, 40.0, 900.0):
        Dq = ref.matrix(w) / np.outer(ref.scale, ref.scale)
        for key in VARIANTS[1:]:
            fm = FullModel(case, key)
            s = fm.scale_at(w)
            Gt = fm.G.T @ Dq @ fm.G
            assert np.max(np.abs(fm.matrix(w) / np.outer(s, s) - Gt)) <= 1e-12 * np.max(np.abs(Gt)), key


def test_ill_conditioned_root_is_not_certified(arm):
    """A 1e15 kg payload: the count near the second frequency cannot be told from rounding."""
    case = arm.with_values({"payload.mass": 1e15})
    c = Counter(case)
    w = frequencies(case, 3).omega[1]
    ok, _, reason = c.check_root(w, 1)
    assert not ok and "not reliable" in reason


@pytest.mark.parametrize("kind, n, seed", [("wide", 24, 12), ("realistic", 24, 21)])
def test_random_parameter_sets_certified_or_flagged(kind, n, seed):
    """A sampled subset of the bench's sweeps (bench/bench_certify.py runs 2000 of each):
    no unflagged failure of any check; over realistic ranges nothing flagged either."""
    rng = np.random.default_rng(seed)
    names = STIFFNESSES + MASSES
    flagged = 0
    for _ in range(n):
        values = wide_case(rng) if kind == "wide" else realistic_case(rng)
        r = check_case(values, monotone=(names[rng.integers(len(names))],))
        assert r["flagged"] or not r["failed"], (values, r)
        flagged += r["flagged"]
    if kind == "realistic":
        assert flagged == 0


def test_fold_first_frequency_does_not_depend_on_the_number_of_modes(arm):
    """Exact folds (theta2 = +-180 deg), realistic parameter sets: omega_1 asked with 1, 3
    or 8 modes agrees to 1e-10 (achieved 1.1e-11 over 60 sets; the issue saw 1e-5)."""
    rng = np.random.default_rng(7)
    for _ in range(8):
        values = realistic_case(rng)
        th = list(values["configuration.theta_deg"])
        th[1] = float(rng.choice([-180.0, 180.0]))
        case = arm.with_values({**values, "configuration.theta_deg": tuple(th)})
        specs = [frequencies(case, n) for n in (1, 3, 8)]
        assert all(s.count_checked for s in specs)
        assert max(abs(s.omega[0] / specs[0].omega[0] - 1) for s in specs) <= 1e-10


def test_closed_form_member_stiffness_and_its_rounding_bound_near_poles():
    """Near a clamped-clamped frequency cond(B) overstates the error of F B^-1's entries;
    the closed form is used there with its own entrywise bound kappa eps |D|. Checked
    against the same formula in extended precision (64-bit mantissa) from 1e-12 to 1e-2
    off the first four poles (achieved: 0.2 of the bound), and equal to F B^-1 away from
    them."""
    eps = np.finfo(float).eps
    worst = 0.0
    for root in (4.730040744862704, 7.853204624095838, 10.995607838001671, 14.137165491257464):
        for rel in (1e-12, 1e-9, 1e-6, 1e-4, 1e-2):
            for nu in (root * (1 - rel), root * (1 + rel)):
                D, kappa = beam.closed_form_stiffness_hat(nu)
                ref, _ = beam.closed_form_stiffness_hat(np.longdouble(nu))
                worst = max(worst, float(np.max(np.abs(D - ref) / (kappa * eps * np.abs(ref)))))
                B, _ = beam._end_matrices(nu)
                assert kappa < np.linalg.cond(B, 1)
    assert worst <= 1.0
    for nu in (1.0, 2.5, 6.0, 9.3, 20.0, 39.0):
        B, F = beam._end_matrices(nu)
        ref = np.linalg.solve(B.T, F.T).T
        assert np.max(np.abs(beam.closed_form_stiffness_hat(nu)[0] - ref)) <= 1e-14 * np.max(np.abs(ref))


def test_root_near_a_member_pole_is_certified():
    """The one realistic case of 2000 (bench seed 1, case 1155) flagged before the closed
    form: link 1 at nu = 4.73022, 4e-5 above its first clamped-clamped frequency, at the
    second flexible root (cond(B) 6e4 gave a root error bound of 3e-7)."""
    case = default_model().with_values({
        "link1.length": 162.21187866142793, "link1.mass_per_length": 0.1359136787578507,
        "link1.flexural_rigidity": 10320967.678381577, "link2.length": 0.38365415441248407,
        "link2.mass_per_length": 6.389828002383984, "link2.flexural_rigidity": 116946.1244337446,
        "end_effector.length": 6.608065813076424, "payload.mass": 1712.7280359990848,
        "payload.inertia": 79135.50006728878, "payload.offset": 0.2063938988005786,
        "shuttle.mass": 69238.13347105053, "shuttle.inertia": 4523817.513220011,
        "shuttle.offset": 6.712081671420238,
        "joints.locked_stiffness": (729542.3353377973, 62411.850724468844, 111424.94354628919),
        "joints.gear_inertia": (10682.457029021925, 6836.668007802246, 0.0),
        "configuration.locked": (False, True, False), "configuration.base": "free",
        "configuration.theta_deg": (-105.3849443925252, 22.404760294397704, 65.59330079513703)})
    r = check_case(case.values)
    assert not r["flagged"] and not r["failed"], r
    assert abs(beam.nu_of(frequencies(case, 2).omega[1], case.L1, case.m1, case.EI1) / 4.730040744862704 - 1) < 1e-4
