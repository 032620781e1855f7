"""Input shaping (issue 20): shapers, participation, and rest-to-rest slews on the simulator.

Every acceptance figure is computed here from the Simulator's SimState: the residual is the RMS
of the payload deflection |tip_deflection| over a fixed window after the (shaped) move, the same
window for the unshaped and the shaped run of one move.  Choices to keep the file at about two
minutes: rate slews are trapezoids (2 s ramps; a rate step restarts the integrator at every
shifted copy and costs 5-30x more), torque slews smooth bang-bang (1 - cos); the window is two
damped periods of the lowest shaped mode; samples every 0.25 s.  The acceptance slews are the
operator's (:func:`_operator_slew`): ``auto`` is verified by simulation in the design
(srms_core.shaping.verification) and the residual is measured again here from this file's own runs.  docs/shaping.md quotes the
figures (printed with ``pytest -s``).
"""
import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest
import scipy.optimize

import srms_core
from srms_core.reduced.joints import DriveParams
from srms_core.reduced.profiles import SmoothBangBang, Table, read_command_file
from srms_core.shaping.design import design_shaper, planned_slew_deg, verified_design
from srms_core.shaping.participation import mode_participation, reduced_model
from srms_core.shaping.profile import ShapedProfile
from srms_core.shaping.shapers import band_shaper, convolve, ei, relative_residual, residual, zv, zvd
from srms_core.shaping.verification import verify_candidates
from srms_core.sim.scenarios import JOINT_NAMES, run
from srms_core.sim.simulator import Simulator

ARM = srms_core.default_model()
SAMPLE = 0.25


def _released(j, base="fixed", theta=None, arm=ARM):
    locked = [True] * 3
    locked[j] = False
    return arm.with_configuration(locked=locked, base=base, theta_deg=theta)


def _rms(ser, t0, window):
    d = np.linalg.norm(ser["tip_deflection"], axis=1)
    sel = (ser.t >= t0 - 1e-9) & (ser.t <= t0 + window + 1e-9)
    return float(np.sqrt(np.mean(d[sel] ** 2)))


def _run(arm, j, drive, profile, duration, drive_params=None):
    sim = Simulator(arm, drive_params=drive_params)
    sim.set_profile(j, drive, profile)
    return run(sim, duration, SAMPLE)


def _slew(j, drive):
    """(profile, end of move [s]) of the robustness test: a 20 s trapezoidal rate slew at 40 % of
    the servo's torque limit over Kv (at most 0.002 rad/s: 2 deg), or a 2 x 10 s smooth bang-bang
    of 2000 N m (500 N m on the wrist)."""
    if drive == "velocity":
        r = min(0.4 * 1.0e4 / DriveParams().rate_gain[j], 0.002)
        return Table([0.0, 2.0, 18.0, 20.0], [0.0, r, r, 0.0]), 20.0
    return SmoothBangBang(2000.0 if j < 2 else 500.0, 10.0), 20.0


def _operator_slew(arm, j, drive):
    """(profile, end of move [s]) of the acceptance slews, sized from the drive's limits:
    torque: a 2 x 10 s smooth bang-bang of 2000 N m (20 % of the 1e4 N m torque limit) on every
    joint; rate: a 20 s trapezoid (2 s ramps) at the rate whose ramp takes 40 % of the torque
    limit on the joint's rigid effective inertia J (the rest left to the servo's transient and the
    elastic reaction; asserted unsaturated in the run), at most the rate limit.  J from the rigid
    plan of a smooth bang-bang, angle = T t_half^2 / (2 J) (the profile's double integral)."""
    dp = DriveParams()
    if drive == "effort":
        return SmoothBangBang(2000.0, 10.0), 20.0
    T, th = 2000.0, 10.0
    J = T * th ** 2 / (2.0 * math.radians(planned_slew_deg(arm, j, "effort", SmoothBangBang(T, th), 2 * th)))
    r = min(dp.rate_limit[j], 0.4 * dp.torque_limit[j] * 2.0 / J)
    return Table([0.0, 2.0, 18.0, 20.0], [0.0, r, r, 0.0]), 20.0


def _compare(arm, j, drive, profile, t_move, design, run_arm=None, drive_params=None):
    """(unshaped RMS, shaped RMS) over [t_move + added, + 2 lowest periods]."""
    t0 = t_move + design.added_time
    window = 2.0 * design.lowest_period
    out = []
    for p in (profile, ShapedProfile(profile, design.shaper)):
        ser = _run(run_arm or arm, j, drive, p, t0 + window, drive_params)
        out.append(_rms(ser, t0, window))
    return out


# -- shapers ---------------------------------------------------------------------------------

@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.185, 0.3])
def test_shapers_meet_their_conditions(zeta):
    w, h = 0.8, 1e-5
    K = math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))      # Singer and Seering (1990)
    np.testing.assert_allclose(zv(w, zeta).amplitudes, np.array([1, K]) / (1 + K), rtol=0, atol=1e-14)
    np.testing.assert_allclose(zvd(w, zeta).amplitudes, np.array([1, 2 * K, K * K]) / (1 + K) ** 2, rtol=0, atol=1e-14)
    for s in (zv(w, zeta), zvd(w, zeta)):
        assert abs(s.amplitudes.sum() - 1) < 1e-14 and s.residual(w, zeta)[0] < 1e-12
        # the residual of the impulse train at its own mode, independently of Shaper.residual
        wd = w * math.sqrt(1 - zeta ** 2)
        v = s.amplitudes * np.exp(zeta * w * (s.times - s.times[-1]))
        assert abs(np.sum(v * np.exp(1j * wd * s.times))) < 1e-12
    d = zvd(w, zeta)
    assert abs(d.residual(w + h, zeta)[0] - d.residual(w - h, zeta)[0]) / (2 * h) < 1e-6    # dV/domega = 0
    wd = w * math.sqrt(1 - zeta ** 2)
    assert zv(w, zeta).duration == pytest.approx(math.pi / wd) and d.duration == pytest.approx(2 * math.pi / wd)
    grid = np.linspace(0.5 * w, 1.5 * w, 2001)
    for V in (0.02, 0.05, 0.15, 0.5):
        e = ei(w, zeta, V)
        # relative to the unshaped command at the same time, from the impulse train directly
        r = [abs(np.sum(e.amplitudes * np.exp(-_pole(x, zeta) * e.times))) for x in (w - h, w, w + h)]
        assert r[1] == pytest.approx(V, abs=1e-10) and abs(r[2] - r[0]) / (2 * h) < 1e-6
        assert np.all(e.amplitudes > 0) and abs(e.amplitudes.sum() - 1) < 1e-12
        for side in ((0.5 * w, w), (w, 1.5 * w)):            # a zero on either side of the hump
            m = scipy.optimize.minimize_scalar(lambda x: e.residual(x, zeta)[0], bounds=side, method="bounded",
                                               options={"xatol": 1e-12})
            assert m.fun < 1e-7, (V, side, m.fun)       # 3e-9 achieved: Brent's x tolerance 1.5e-8 x
        if V <= 0.05:                    # EI's band where R <= V_tol is wider than ZVD's (default V)
            rz = relative_residual(zvd(w, zeta).times, zvd(w, zeta).amplitudes, grid, zeta)
            re = relative_residual(e.times, e.amplitudes, grid, zeta)
            assert np.count_nonzero(re <= V) > np.count_nonzero(rz <= V)
    # undamped EI: Singhose's closed form
    np.testing.assert_allclose(ei(1.0, 0.0, 0.05).amplitudes, [1.05 / 4, 0.95 / 2, 1.05 / 4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ei(1.0, 0.0, 0.05).times, [0.0, math.pi, 2 * math.pi], rtol=0, atol=1e-10)


@pytest.mark.parametrize("zeta", [0.05, 0.185])
def test_ei_relative_to_an_impulse_is_singhoses_damped_ei(zeta):
    """relative_to='impulse' holds Singer and Seering's V = V_tol: its amplitudes are those of
    Singhose's curve fits of the damped EI (Singhose 2009, Table 1) to 1.8e-3 (achieved, zeta <= 0.185,
    V <= 0.15); with damping, the default EI (relative to the unshaped move) is a different shaper."""
    for V in (0.02, 0.05, 0.15):
        e, z = ei(1.0, zeta, V, "impulse"), zeta
        a1 = 0.24968 + 0.24961 * V + 0.80008 * z + 1.23328 * V * z + 0.49599 * z**2 + 3.17316 * V * z**2
        a3 = 0.25149 + 0.21474 * V - 0.83249 * z + 1.41498 * V * z + 0.85181 * z**2 - 4.90094 * V * z**2
        np.testing.assert_allclose(e.amplitudes[[0, 2]], [a1, a3], rtol=0, atol=2e-3)
        assert e.residual(1.0, zeta)[0] == pytest.approx(V, abs=1e-10)
        assert abs(ei(1.0, zeta, V).amplitudes[0] - e.amplitudes[0]) > 1e-3


def _pole(omega, zeta):
    """lambda = -zeta omega + i omega_d of a mode."""
    return -zeta * omega + 1j * omega * math.sqrt(1 - zeta ** 2)


def test_convolution_and_band_cascade():
    a, b = zv(1.0, 0.02), zvd(3.7, 0.1)
    c = convolve(a, b)
    grid = np.linspace(0.2, 6.0, 300)
    np.testing.assert_allclose(c.residual(grid, 0.0), a.residual(grid, 0.0) * b.residual(grid, 0.0), atol=1e-12)
    assert c.duration == pytest.approx(a.duration + b.duration)
    for kind in ("zv", "zvd", "ei"):
        s = band_shaper(kind, 0.73, 1.02, 0.0, 0.05)
        assert s.residual(np.linspace(0.73, 1.02, 400), 0.0).max() <= 0.05 + 1e-9
    # damped (the rate servo's zeta): the band is held against the unshaped move, R = V exp(zeta omega t_n)
    w = np.linspace(0.17, 0.23, 400)
    for kind in ("zv", "zvd", "ei"):
        s = band_shaper(kind, 0.17, 0.23, 0.185, 0.05)
        r = [abs(np.sum(s.amplitudes * np.exp(-_pole(x, 0.185) * s.times))) for x in w]
        assert max(r) <= 0.05 + 1e-9
    with pytest.raises(ValueError, match="vibration tolerance V"):
        ei(1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="vibration tolerance V"):
        ei(1.0, 0.0, 0.0)


def test_participation_is_the_static_share_of_the_undamped_modes():
    """Torque drive, no damping: share_k = f_k^2 / omega_k^2 / sum, f_k = phi_k^T b, from
    scipy.linalg.eigh of the linearised model (an independent path to the first-order residues)."""
    import scipy.linalg
    for j, base in ((0, "fixed"), (1, "free"), (2, "fixed")):
        arm = _released(j, base)
        m = reduced_model(arm)
        K, M = m.linearise(arm.theta)
        lam, V = scipy.linalg.eigh(K, M)
        k0 = m.n_near_zero()
        f = V[:, k0:].T[:, m.layout.theta[j]]
        s = f ** 2 / lam[k0:]
        p = mode_participation(arm, j, "effort", model=m)
        n = min(6, len(p))
        np.testing.assert_allclose([x.omega for x in p[:n]], np.sqrt(lam[k0:k0 + n]), rtol=1e-6)    # 7e-8 achieved (non-symmetric eig)
        np.testing.assert_allclose([x.share for x in p[:n]], (s / s.sum())[:n], rtol=1e-5, atol=1e-9)


def test_perturbed_arm_has_every_frequency_ten_percent_higher():
    """The robustness arm: every stiffness x 1.21 (links EI, joint springs) and the rate gain x 1.1,
    so M s^2 + 1.1 Kv s + 1.21 K = 0 has exactly 1.1 x the poles (zeta unchanged)."""
    arm, pert, dp = _released(0), _perturbed(_released(0)), _perturbed_drives()
    for drive in ("effort", "velocity"):
        a = mode_participation(arm, 0, drive)[:3]
        b = mode_participation(pert, 0, drive, drive_params=dp)[:3]
        np.testing.assert_allclose([y.omega / x.omega for x, y in zip(a, b)], 1.1, rtol=1e-6)
        np.testing.assert_allclose([y.zeta for y in b], [x.zeta for x in a], atol=1e-6)


def _perturbed(arm):
    v = arm.values
    return arm.with_values({"link1.flexural_rigidity": 1.21 * v["link1.flexural_rigidity"],
                            "link2.flexural_rigidity": 1.21 * v["link2.flexural_rigidity"],
                            "joints.locked_stiffness": tuple(1.21 * np.asarray(v["joints.locked_stiffness"])),
                            "joints.unlocked_stiffness": tuple(1.21 * np.asarray(v["joints.unlocked_stiffness"]))})


def _perturbed_drives():
    return DriveParams(rate_gain=1.1 * DriveParams().rate_gain)


# -- acceptance: rest-to-rest slews ------------------------------------------------------------

CASES = []
_rng = np.random.default_rng(20)
for _i in range(12):
    _theta = (float(_rng.uniform(30, 150)), float(_rng.uniform(-90, 90)), float(_rng.uniform(-90, 90)))
    CASES.append((_i % 3, ("fixed", "free")[(_i // 3) % 2], ("velocity", "effort")[_i // 6], tuple(round(t, 1) for t in _theta)))


@pytest.mark.parametrize("j,base,drive,theta", CASES)
def test_shaped_slew_leaves_five_percent_of_the_residual(j, base, drive, theta):
    """12 seeded random configurations: each joint alone, both bases, rate servo and torque, the
    operator's slews.  ``auto`` verified by simulation in the design; the residual ratio measured
    again from this file's own runs (the design's window: [t_move + added, + 2 lowest periods])."""
    arm = _released(j, base, theta)
    profile, t_move = _operator_slew(arm, j, drive)
    slew = planned_slew_deg(arm, j, drive, profile, t_move)
    c0 = time.perf_counter()
    predicted = design_shaper(arm, j, "auto", drive, 3, slew_deg=slew)
    c1 = time.perf_counter()
    d = verified_design(arm, j, drive, profile, t_move, 3, slew_deg=slew)
    c2 = time.perf_counter()
    v = d.verification
    t0, window = t_move + d.added_time, 2.0 * d.lowest_period
    end = SAMPLE * math.ceil((t0 + window) / SAMPLE)     # on the sample grid, as the design's runs
    un, sh = (_run(arm, j, drive, p, end) for p in (profile, ShapedProfile(profile, d.shaper)))
    ratio = _rms(sh, t0, window) / _rms(un, t0, window)
    kinds = [m["kind"] for m in d.modes]
    print(f"\nSLEW joint {j + 1} {base} {drive} theta {theta} slew {slew:.2f} deg "
          f"(done {math.degrees(un['theta'][-1][j] - un['theta'][0][j]):.2f}): modes "
          f"{[round(m['omega_rad_s'], 3) for m in d.modes]} {kinds} {d.combination} added {d.added_time:.2f} s "
          f"(convolution {d.convolution_time:.2f} s, period {d.lowest_period:.2f} s) ratio {ratio:.4f}; checked "
          + ", ".join(f"{c['label']} +{c['added_time_s']:.2f} s {c['ratio']:.4f}" for c in v["checked"])
          + f"; design {c1 - c0:.1f} s, verification +{c2 - c1:.1f} s ({len(v['checked']) + 1} runs)")
    assert v["verified"] and v["warning"] is None
    assert ratio <= 0.05                                            # issue 20's acceptance
    # the design's simulated ratio is this run's (to 1e-5, 4e-6 achieved: its unshaped run is extended
    # in pieces when a second candidate needs a later window; exact otherwise)
    assert v["checked"][-1]["ratio"] == pytest.approx(ratio, rel=1e-5, abs=0)
    # in order of added time, the shorter ones failed (the linear prediction among them)
    added = [c["added_time_s"] for c in v["checked"]]
    assert added == sorted(added) and added[0] <= predicted.added_time + 1e-9
    assert all(c["ratio"] > 0.05 for c in v["checked"][:-1])
    assert max(np.abs(un["effort"][:, j]).max(), np.abs(sh["effort"][:, j]).max()) < DriveParams().torque_limit[j]
    # added time: ZV designs and single-mode ZVD within one lowest period (EI and multi-mode ZVD may
    # exceed it: docs/shaping.md, the bound)
    if set(kinds) == {"zv"} or kinds == ["zvd"]:
        assert d.added_time <= d.lowest_period
    # a fallback is reported (EI factors are convolved, no fallback)
    assert d.combination == "simultaneous" or d.warnings or set(kinds) == {"ei"}


def test_point_designs_zv_within_one_period_zvd_not_shorter():
    """The point designs (no band) of the 12 configurations: one simultaneous train of several modes,
    shorter than the convolution; ZV within one lowest period, ZVD no shorter than it (the bound
    of test_multimode.py)."""
    for j, base, drive, theta in CASES:
        arm = _released(j, base, theta)
        zv_d, zvd_d = (design_shaper(arm, j, k, drive, 3) for k in ("zv", "zvd"))
        print(f"\nPOINT joint {j + 1} {base} {drive}: ZV {zv_d.added_time:.2f} s (conv. {zv_d.convolution_time:.2f}) "
              f"ZVD {zvd_d.added_time:.2f} s (conv. {zvd_d.convolution_time:.2f}, period {zvd_d.lowest_period:.2f})")
        for e in (zv_d, zvd_d):
            assert len(e.modes) == 1 or (e.combination == "simultaneous" and e.added_time < e.convolution_time)
        assert zv_d.added_time <= zv_d.lowest_period
        assert zvd_d.lowest_period * (1 - 1e-9) <= zvd_d.added_time


@pytest.mark.parametrize("j,base,drive", [(0, "fixed", "velocity"), (2, "free", "effort")])
def test_ei_and_zvd_keep_ten_percent_on_an_arm_ten_percent_off(j, base, drive):
    """Designed on the nominal arm, run on the perturbed one.  The simulated ratio is checked against
    the linear prediction from the impulse train: the unshaped run's window fitted by the perturbed
    arm's first two poles lambda_k, each term times S_k = sum_i A_i exp(-lambda_k t_i) (the residual
    against the unshaped move's at the same time, R = |S| = Singer's V exp(zeta omega t_n))."""
    arm = _released(j, base)
    pert, dp = _perturbed(arm), _perturbed_drives()
    lam = np.array([_pole(m.omega, m.zeta) for m in mode_participation(pert, j, drive, drive_params=dp)[:2]])
    profile, t_move = _slew(j, drive)
    ratios, predicted = {}, {}
    for kind in ("zv", "zvd", "ei"):
        d = design_shaper(arm, j, kind, drive, 3)
        t0, window = t_move + d.added_time, 2.0 * d.lowest_period
        un, sh = (_run(pert, j, drive, p, t0 + window, dp) for p in (profile, ShapedProfile(profile, d.shaper)))
        ratios[kind] = _rms(sh, t0, window) / _rms(un, t0, window)
        sel = (un.t >= t0 - 1e-9) & (un.t <= t0 + window + 1e-9)
        basis = np.exp(np.outer(un.t[sel], lam))
        fit = np.linalg.lstsq(np.hstack([basis.real, -basis.imag]), un["tip_deflection"][sel], rcond=None)[0]
        coef = fit[:2] + 1j * fit[2:]                                  # y = Re(sum_k C_k exp(lambda_k t))
        S = np.array([np.sum(d.shaper.amplitudes * np.exp(-x * d.shaper.times)) for x in lam])
        shaped = (basis * S) @ coef
        predicted[kind] = float(np.sqrt(np.mean(np.sum(shaped.real ** 2, axis=1))) / _rms(un, t0, window))
    print(f"\nROBUST joint {j + 1} {base} {drive}, arm 10 % stiffer in frequency: residual ratio (predicted from "
          f"the poles {np.round(abs(lam), 4)} rad/s) " + ", ".join(f"{k} {v:.4f} ({predicted[k]:.4f})"
                                                           for k, v in ratios.items()))
    assert ratios["zvd"] <= 0.10 and ratios["ei"] <= 0.10
    assert ratios["zv"] > ratios["zvd"]
    # the rate servo's slew is linear to 0.3 % (achieved); the free wrist's torque slew (4 deg) to 17 %,
    # the path's and the velocity terms' share (docs/shaping.md, large wrist torque slew)
    for k in ratios:
        assert ratios[k] == pytest.approx(predicted[k], rel=0.01 if drive == "velocity" else 0.2)


def test_large_angle_slew_needs_the_path_band():
    """1-0-1, elbow torque slew 30 -> 70 deg: the first mode 0.99 -> 0.77 rad/s (paper Table 2: 0.98
    at 30 deg, 0.73 at 90 deg).  Designed at the start only, the shaper misses; over the band it
    keeps <= 10 %.  Both band designs are measured (ZV cascade and EI)."""
    arm = _released(1, "fixed", (90.0, 30.0, 0.0))
    t_half = 30.0
    torque = 2000.0 * 40.0 / planned_slew_deg(arm, 1, "effort", SmoothBangBang(2000.0, t_half), 2 * t_half)
    profile = SmoothBangBang(torque, t_half)
    slew = planned_slew_deg(arm, 1, "effort", profile, 2 * t_half)
    fixed = design_shaper(arm, 1, "zv", "effort", 3)
    designs = {"fixed zv at start": fixed, "path zv cascade": design_shaper(arm, 1, "zv", "effort", 3, slew_deg=slew),
               "path ei": design_shaper(arm, 1, "ei", "effort", 3, slew_deg=slew),
               "path auto": design_shaper(arm, 1, "auto", "effort", 3, slew_deg=slew)}
    t0 = 2 * t_half + max(d.added_time for d in designs.values())
    window = 2.0 * fixed.lowest_period * 1.35        # two periods of the end configuration's first mode
    ser = _run(arm, 1, "effort", profile, t0 + window)
    un = _rms(ser, t0, window)
    final = float(np.degrees(ser["theta"][-1][1]))
    ratios = {}
    for name, d in designs.items():
        ser = _run(arm, 1, "effort", ShapedProfile(profile, d.shaper), t0 + window)
        ratios[name] = _rms(ser, t0, window) / un
    band = designs["path ei"].modes[0]["band_rad_s"]
    print(f"\nLARGE slew elbow 30 -> {final:.1f} deg ({torque:.0f} N m peak), mode 1 band {band[0]:.3f}-{band[1]:.3f}"
          f" rad/s, unshaped {un:.3e} m: " + ", ".join(f"{k} {v:.4f} (+{designs[k].added_time:.2f} s)"
                                                   for k, v in ratios.items()))
    assert final - 30.0 >= 30.0
    assert ratios["path auto"] <= 0.10
    assert ratios["fixed zv at start"] > 3 * ratios["path auto"]


def test_verification_without_a_passing_candidate_takes_the_lowest_and_warns():
    """A target no candidate meets: the lowest simulated ratio is chosen, verified false, a warning
    naming every candidate; each ratio is this file's own run's (the same window)."""
    arm = _released(0, "fixed", CASES[0][3])
    profile, t_move = _operator_slew(arm, 0, "velocity")
    slew = planned_slew_deg(arm, 0, "velocity", profile, t_move)
    cands = [(k, design_shaper(arm, 0, k, "velocity", 1, slew_deg=slew)) for k in ("ei", "zv")]
    i, v = verify_candidates(arm, 0, "velocity", profile, t_move, cands, 1e-6)
    ratios = {}
    for k, d in cands:
        t0, window = t_move + d.added_time, 2.0 * d.lowest_period
        end = SAMPLE * math.ceil((t0 + window) / SAMPLE)
        un, sh = (_run(arm, 0, "velocity", p, end) for p in (profile, ShapedProfile(profile, d.shaper)))
        ratios[k] = _rms(sh, t0, window) / _rms(un, t0, window)
    print(f"\nNO PASS (target 1e-6): {ratios}, chosen {v['chosen']}")
    assert [c["label"] for c in v["checked"]] == ["zv", "ei"]          # in order of added time
    assert [c["ratio"] for c in v["checked"]] == pytest.approx([ratios["zv"], ratios["ei"]], rel=1e-5)
    assert cands[i][0] == min(ratios, key=ratios.get) == v["chosen"]
    assert not v["verified"] and "no candidate" in v["warning"] and all(k in v["warning"] for k in ratios)
    with pytest.raises(ValueError, match=r"target residual must be .*\(0, 1\)"):
        verify_candidates(arm, 0, "velocity", profile, t_move, cands, 1.5)


def _calibration(rel_sigma):
    """A calibration report (schema srms.calibration/1) of link 2's EI with ``rel_sigma``."""
    ei2 = ARM.values["link2.flexural_rigidity"]
    return {"schema": "srms.calibration/1", "params": ARM.to_nested(), "success": True, "identifiable": True,
            "parameters": [{"name": "link2.flexural_rigidity", "value": ei2, "sigma": rel_sigma * ei2,
                            "sigma_scaled": rel_sigma * ei2, "relative_sigma": rel_sigma, "log_scale": True,
                            "targets": ["link2.flexural_rigidity"], "identifiable": True}],
            "correlation": {"names": ["link2.flexural_rigidity"], "matrix": [[1.0]]}}


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "srms_core", *args], capture_output=True, text=True, timeout=300)


def test_calibration_spread_sets_the_insensitivity(tmp_path):
    kinds = {}
    for rel in (1e-4, 0.3):
        path = tmp_path / f"fit{rel}.json"
        path.write_text(json.dumps(_calibration(rel)))
        out = _cli("shape", "--joints", "0-1-1", "--joint", "1", "--drive", "effort", "--modes", "1",
                   "--from-calibration", str(path), "--json")
        assert out.returncode == 0, out.stderr
        rep = json.loads(out.stdout)
        m = rep["modes_shaped"][0]
        spread = rep["frequency_spread"]["spread"]
        kinds[rel] = m["kind"]
        assert not rep["verification"]["verified"] and "no base profile" in rep["verification"]["reason"]
        w = np.linspace(m["band_rad_s"][0], m["band_rad_s"][1], 50)
        assert residual(rep["impulses"]["times_s"], rep["impulses"]["amplitudes"], w, 0.0).max() <= 0.05 + 1e-9
        print(f"\nCALIBRATION sigma(EI2) {rel:g}: spread {spread:.4f}, mode 1 {m['kind']}, "
              f"added {rep['added_time_s']:.2f} s")
    assert kinds[1e-4] == "zv" and kinds[0.3] != "zv"


def test_shape_cli_output_is_a_command_file(tmp_path):
    out = _cli("shape", "--joints", "1-1-0", "--joint", "3", "--smooth-bang-bang", "3:2000:10", "--shaper", "zvd",
               "--output", str(tmp_path / "c.csv"), "--json")
    assert out.returncode == 0, out.stderr
    rep = json.loads(out.stdout)
    assert rep["schema"] == "srms.shape/1" and rep["inputs"]["drive"] == "effort"
    assert not rep["verification"]["verified"] and "only 'auto'" in rep["verification"]["reason"]
    assert rep["move_time_s"]["shaped"] == pytest.approx(20.0 + rep["added_time_s"])
    cols = read_command_file(tmp_path / "c.csv", JOINT_NAMES)
    iface, table = cols[2]
    from srms_core.shaping.shapers import Shaper
    shaped = ShapedProfile(SmoothBangBang(2000.0, 10.0), Shaper(np.array(rep["impulses"]["times_s"]),
                                                                np.array(rep["impulses"]["amplitudes"])))
    t = np.linspace(0.0, rep["move_time_s"]["shaped"] + 5.0, 777)
    assert iface == "effort"
    np.testing.assert_allclose([table(x) for x in t], [shaped(x) for x in t], atol=2000.0 * 3e-4)


def test_simulate_shaper_cli():
    """simulate --shaper auto; the verification runs with the run's settings (--no-foreshortening
    here): its shaped RMS is the one of the run's own series over the same window."""
    out = _cli("simulate", "--joints", "1-1-0", "--duration", "60", "--smooth-bang-bang", "3:2000:10", "--shaper",
               "auto", "--no-foreshortening", "--sample-dt", str(SAMPLE), "--json")
    assert out.returncode == 0, out.stderr
    rep = json.loads(out.stdout)
    s = rep["summary"]
    m = s["shaper"]["modes_shaped"][0]
    t0, window = s["shaper"]["move_end_s"], 4.0 * math.pi / (m["omega_rad_s"] * math.sqrt(1.0 - m["zeta"] ** 2))
    t, d = np.array(rep["t"]), np.linalg.norm(rep["tip_deflection"], axis=1)
    sel = (t >= t0 - 1e-9) & (t <= t0 + window + 1e-9)
    assert t[-1] >= t0 + window
    own = float(np.sqrt(np.mean(d[sel] ** 2)))
    assert s["shaper"]["added_time_s"] > 0 and s["residual_vibration"]["t_from_s"] == pytest.approx(
        s["shaper"]["move_end_s"])
    v = s["shaper"]["verification"]
    assert v["verified"] and v["checked"][-1]["ratio"] <= 0.05
    # 9e-4 achieved (the run lasts 60 s, the verification's ends with the window: other adaptive steps);
    # the same run with foreshortening, the default, differs by 9e-3
    assert v["checked"][-1]["shaped_rms_m"] == pytest.approx(own, rel=3e-3)
    assert v["checked"][-1]["added_time_s"] == pytest.approx(s["shaper"]["added_time_s"])
    print(f"\nSIMULATE --shaper auto: checked {[(c['label'], round(c['ratio'], 4)) for c in v['checked']]}")


@pytest.mark.parametrize("args,names", [
    (["--joints", "1-1-1", "--joint", "2"], "--joint 2 is locked"),
    (["--joints", "1-0-1", "--joint", "2", "--theta-deg", "90", "0", "90", "--drive", "effort", "--modes", "1"],
     "rigid-body/mechanism motion"),
    (["--joints", "1-0-1", "--joint", "2", "--shaper", "ei", "--vibration-tolerance", "1.5"], "--vibration-tolerance must"),
    (["--joints", "1-0-1", "--joint", "2", "--from-calibration", "srms_core/data/default.yaml"],
     "not a calibration report"),
])
def test_bad_input_exits_2_naming_the_parameter(args, names):
    out = _cli("shape", *args)
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and names in lines[0], out.stderr
