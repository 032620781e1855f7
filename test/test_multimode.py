"""Simultaneous multi-mode ZV / ZVD shapers (srms_core/shaping/multimode.py, issue 20).

Every mode's condition is checked from the impulse train with two independent computations
(``residual`` and a direct complex sum written here), dV/domega of ZVD by a one-sided finite
difference (a simple zero, i.e. no derivative condition, gives |dS/domega| ~ t_n there; a double
zero gives ~ 0), and the durations against two references: the theorem in the module docstring
(no positive train meeting a mode's ZV is shorter than T_d/2, its ZVD than T_d; the LP at that
length is infeasible unless the other modes are cancelled by the lowest mode's own shaper, as
odd harmonics are) and the convolution of single-mode shapers (a feasible train, so never
shorter).  Figures printed with ``pytest -s``; docs/shaping.md quotes them.
"""
import math

import numpy as np
import pytest

from srms_core.shaping.design import combine_shapers
from srms_core.shaping.multimode import lp_shaper, mode_conditions, simultaneous_shaper
from srms_core.shaping.shapers import band_shaper, convolve, residual, zv, zvd

SEED, N_SETS = 2007, 40


def _campaign():
    rng = np.random.default_rng(SEED)
    for _ in range(N_SETS):
        n = int(rng.integers(2, 5))
        yield [(float(w), float(z)) for w, z in zip(rng.uniform(0.1, 50.0, n), rng.uniform(0.0, 0.3, n))]


def _direct_v(times, amps, w, z):
    """|sum_j A_j exp(zeta w (t_j - t_n)) exp(i w_d t_j)| written out (Singer & Seering 1990, Eq. 3)."""
    wd = w * math.sqrt(1 - z * z)
    return abs(sum(a * math.exp(z * w * (t - times[-1])) * complex(math.cos(wd * t), math.sin(wd * t))
                   for t, a in zip(times, amps)))


def _period(w, z):
    return 2 * math.pi / (w * math.sqrt(1 - z * z))


@pytest.mark.parametrize("kind", ["zv", "zvd"])
def test_simultaneous_shaper_meets_every_mode_on_random_mode_sets(kind):
    worst_v, worst_dv, shorter, within, lp_within, n = 0.0, 0.0, [], 0, 0, 0
    for modes in _campaign():
        designed = [(kind, w, z) for w, z in modes]
        r = simultaneous_shaper(designed)
        s = r.shaper
        assert r.simultaneous, r.note
        assert s.times[0] == 0.0 and np.all(np.diff(s.times) > 0)
        assert np.all(s.amplitudes > 0) and abs(s.amplitudes.sum() - 1) < 1e-12
        for w, z in modes:
            v = s.residual(w, z)[0]
            assert abs(v - _direct_v(s.times, s.amplitudes, w, z)) < 1e-14
            worst_v = max(worst_v, v)
            if kind == "zvd":       # forward difference of V in omega, relative step 1e-6
                h = 1e-6 * w
                worst_dv = max(worst_dv, (residual(s.times, s.amplitudes, w + h, z)[0] - v) / h / s.duration)
        lowest = _period(*min(modes))                   # the lowest mode (omega first)
        bound = (0.5 if kind == "zv" else 1.0) * max(_period(w, z) for w, z in modes)
        conv = (zv if kind == "zv" else zvd)
        conv_d = sum(conv(w, z).duration for w, z in modes)
        # the theorem's bound and the convolution: bound <= duration <= convolution
        assert bound * (1 - 1e-9) <= s.duration <= conv_d * (1 + 1e-9)
        shorter.append(s.duration / conv_d)
        n += 1
        within += s.duration <= lowest * (1 + 1e-9)
        # whenever the LP is feasible within one lowest period, the bisection finds a train that short
        if lp_shaper(designed, lowest) is not None:
            lp_within += 1
            assert s.duration <= lowest * (1 + 1e-6)
    print(f"\nMULTIMODE {kind}: {n} random sets (seed {SEED}), max V {worst_v:.1e}, max dV/domega/t_n "
          f"{worst_dv:.1e}, duration / convolution median {np.median(shorter):.3f} min {min(shorter):.3f}; "
          f"within one lowest period {within}/{n} (LP feasible there {lp_within}/{n})")
    assert worst_v < 2e-11                               # 9.7e-12 achieved (POLISH_TOL 1e-11)
    if kind == "zvd":
        assert worst_dv < 2e-6                           # 7.5e-7 achieved; a simple zero: ~0.1-1
        assert within == 0 and lp_within == 0            # the theorem: none within one lowest period
    assert within == lp_within


def test_no_positive_train_is_shorter_than_the_bound_unless_the_modes_are_odd_harmonics():
    """Odd harmonics (omega, 3 omega, undamped): the lowest mode's own ZV / ZVD cancels the third
    harmonic, so the simultaneous train is exactly that shaper, of the bound's length (the
    convolution is 4/3 as long); detuned by 2 %, the LP at the bound is infeasible."""
    for kind, single in (("zv", zv), ("zvd", zvd)):
        r = simultaneous_shaper([(kind, 1.0, 0.0), (kind, 3.0, 0.0)])
        ref = single(1.0, 0.0)
        np.testing.assert_allclose(r.shaper.times, ref.times, atol=1e-9)
        np.testing.assert_allclose(r.shaper.amplitudes, ref.amplitudes, atol=1e-9)
        assert r.convolution_duration == pytest.approx(4 / 3 * ref.duration)
        detuned = [(kind, 1.0, 0.0), (kind, 3.06, 0.0)]
        assert lp_shaper(detuned, ref.duration) is None
        d = simultaneous_shaper(detuned)
        print(f"\nHARMONIC {kind}: omega 1, 3 -> {r.shaper.duration:.6f} s (bound {ref.duration:.6f}); "
              f"1, 3.06 -> {d.shaper.duration:.4f} s (convolution {d.convolution_duration:.4f})")
        assert d.simultaneous and ref.duration * 1.001 < d.shaper.duration < d.convolution_duration


def test_conditions_are_the_residual_at_each_mode():
    """mode_conditions (the LP's rows) against residual on a train that meets nothing."""
    t, a = np.array([0.0, 0.7, 2.1]), np.array([0.2, 0.5, 0.3])
    c = mode_conditions(t, a, [("zv", 1.3, 0.1), ("zvd", 2.9, 0.05)])
    assert len(c) == 3
    assert abs(c[0]) == pytest.approx(residual(t, a, 1.3, 0.1)[0], rel=1e-14)
    assert abs(c[1]) == pytest.approx(residual(t, a, 2.9, 0.05)[0], rel=1e-14)


def test_bad_modes_name_the_parameter():
    with pytest.raises(ValueError, match="kind of mode 2"):
        simultaneous_shaper([("zv", 1.0, 0.0), ("ei", 2.0, 0.0)])
    with pytest.raises(ValueError, match="zeta of mode 1"):
        simultaneous_shaper([("zv", 1.0, 1.0), ("zv", 2.0, 0.0)])
    with pytest.raises(ValueError, match="omega of mode 2"):
        simultaneous_shaper([("zv", 1.0, 0.0), ("zv", -2.0, 0.0)])


def test_band_constraints_keep_a_band_below_the_target():
    """A ZVD band design over [5.4, 6.36] rad/s with a ZV at 0.649 rad/s (the elbow torque case of
    test_shaping.py, undamped): the simultaneous train of the two zeros alone leaves V = 0.12 in
    the band; with the LP's band inequalities it keeps V <= 5 % over the band (400 frequencies,
    not the design's 64), still cancels 0.649 rad/s, and is shorter than the convolution."""
    lo, hi, w2 = 5.4, 6.36, 0.649
    band, point = band_shaper("zvd", lo, hi, 0.0, 0.05), zv(w2, 0.0)
    modes = [{"band_rad_s": [lo, hi], "zeta": 0.0, "omega_rad_s": lo}, {"band_rad_s": [w2, w2], "zeta": 0.0,
                                                                        "omega_rad_s": w2}]
    grid = np.linspace(lo, hi, 400)
    zeros_only = simultaneous_shaper(band.designed + point.designed).shaper
    s, how, warnings = combine_shapers([band, point], modes, 0.05)
    conv = convolve(band, point)
    print(f"\nBAND zvd [{lo}, {hi}] + zv {w2}: zeros alone V {zeros_only.residual(grid).max():.4f}, with the band "
          f"LP {s.residual(grid).max():.4f}, {s.duration:.3f} s against the convolution's {conv.duration:.3f} s")
    assert zeros_only.residual(grid).max() > 0.10                 # 0.12: the zeros alone do not hold the band
    assert how == "simultaneous" and not warnings
    assert s.residual(grid).max() <= 0.05                         # 0.040 achieved (LP bound 0.8 x 5 %)
    assert _direct_v(s.times, s.amplitudes, w2, 0.0) < 1e-13      # 1.1e-14 achieved
    assert s.duration < conv.duration


def test_infeasible_within_the_maximum_falls_back_to_the_convolution_and_says_so():
    """ZVD of 0.8 and 2.9 rad/s within one period of 0.8 rad/s: infeasible (the bound); the result
    is the convolution, flagged and explained; ZV within the same period: feasible."""
    modes = [(0.8, 0.05), (2.9, 0.1)]
    period = _period(*modes[0])
    r = simultaneous_shaper([("zvd", w, z) for w, z in modes], max_duration=period)
    conv = convolve(zvd(*modes[0]), zvd(*modes[1]))
    assert not r.simultaneous and "infeasible" in r.note
    np.testing.assert_array_equal(r.shaper.times, conv.times)
    assert r.conditions < 1e-12 and r.convolution_duration == pytest.approx(conv.duration)
    ok = simultaneous_shaper([("zv", w, z) for w, z in modes], max_duration=period)
    assert ok.simultaneous and ok.shaper.duration <= period
