"""Which coupled modes the run's inputs excite: the resolved set of the step control
chosen from the run, not from a fixed cut-off.

A fixed cut-off (30 rad/s) lies above the released joint's gear-rotor mode only for the
straight arm (23.1 rad/s); on bent arms that mode sits at 34-42 rad/s, and a step drive
excites it strongly (7.7 mm of payload deflection after an elbow slew at theta2 = -120 deg),
so a fixed cut-off damps it (``high_mode_damping``) and leaves it unresolved.  Instead:

* **inputs** (:func:`input_forces`): the generalised force of a unit torque at every joint
  whose drive is active (effort, rate or position servo; a joint torque acts on the
  relative angle; not a brake application, see below), and the static load at the payload centre a free vibration starts from (a release: a step);
* **participation** (:func:`participation`) of input b in mode k (mass-normalised phi_k,
  frequency omega_k of the linearised reduced model, Eq. 28): modal force f_k = phi_k^T b;
  the mode's share of the step (static) response in the payload deflection,
  |C phi_k| |f_k| / omega_k^2 over the sum of these over the flexible modes (C: the
  payload-centre deflection per unit q, the elastic part), and in the strain energy,
  f_k^2 / omega_k^2 over the static compliance sum_j f_j^2 / omega_j^2; the larger of the
  two.  A step input of size F makes mode k oscillate about its static share with the
  amplitude of that share: dropping the mode's vibration (leaving it to the damping of the
  unresolved modes) errs by its share of the response (times the weight below);
* **time content** (:func:`input_spectrum`): a step excites every mode's vibration to its
  static share, a smooth input much less: each share is weighted by the input's residual
  shock-response spectrum at omega_k, computed from the profile actually set (the largest
  vibration amplitude of x'' + w^2 x = w^2 u(t) about the quasi-static x = u over the
  largest |u|: 1 for a step, up to 4 for a step bang-bang, ~ 1/(omega T)^2..3 for a 1-cos of
  half-period T; a rate or position servo's torque is its command through the loop about
  the joint's rigid inertia, a high-pass: gain x command above the loop's bandwidth); the
  largest weight over the run's profiles per joint (a mode an earlier input excited keeps
  vibrating);
* **rule** (:func:`excited_modes`): each weight is normalised to a step's (at most
  :data:`STEP_WEIGHT`: a train of steps rings the whole response as much); for each input,
  the modes above the base cut-off are resolved, largest weighted share first, until the
  weighted shares left unresolved sum to at most :data:`STEP_PARTICIPATION_TOL` (2 %) if
  the input's weight reaches a step's at some mode above the cut-off, else
  :data:`SMOOTH_PARTICIPATION_TOL` (0.5 %).

A brake application is not an input: the brake absorbs the arrested rotor's energy, and the
modes of the braked joint's spring above the cut-off stay quasi-static and damped as with the
fixed cut-off (resolved and undamped, their vibration after a rate slew's brake cost 40 x the
steps, 220 047 against 5 072 for 15 s, and integrated to a spurious energy rise of 4.7e-5
relative over 10 s, halved by rtol / 10: integration error, not physics; quasi-static, the
energy is conserved to 4.7e-7 after the brake's 3.6e-4 loss).
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..modes.craig_bampton import fixed_interface_beta
from .error_modes import RIGID_FREQUENCY

__all__ = ["PARTICIPATION_TOL", "STEP_PARTICIPATION_TOL", "SMOOTH_PARTICIPATION_TOL", "STEP_WEIGHT", "input_forces", "deflection_rows", "participation", "excited_modes",
           "basis_limit", "resolver"]

#: The weight of a step: a mode's weight (its vibration relative to its static share,
#: :func:`input_spectrum`) is normalised to a step's, ``min(W, STEP_WEIGHT)``.  A train of
#: steps (a step bang-bang: W up to 4) makes the whole response ring by as much, the response
#: the dropped mode's error is measured against as well, so no mode counts above a step.
STEP_WEIGHT = 1.0
#: Largest summed share (payload deflection or strain energy of the step response, each
#: mode's share times its weight) left to the unresolved, quasi-static modes, per input, for
#: an input that excites some mode above the cut-off as a step does (weight STEP_WEIGHT: a
#: torque jump, a rate step, a static load's release).  2 %: step inputs are accepted at 3 %
#: of the peak (the reference scenarios and the campaign; 1 % margin for the resolved modes),
#: and a step's vibration in a long ringing mode is not worth resolving below that: at 0.5 %
#: the straight-arm 2000 N m shoulder step slew (test_dynamics_reference's large_fixed)
#: resolves its 91.5/93.3 rad/s joint-spring modes and errs by RMS 3.04 % of the peak
#: (587 657 steps; 3.16 %, 1 187 580 steps with the unclipped weights) against 0.84 %
#: (166 872 steps) with them quasi-static.  Not integration error (rtol 1e-7: RMS 3.57 %) nor
#: the reference's damping (HHT alpha = -0.3 at h = 0.5 ms: algorithmic damping ratio 1.9e-6 at
#: 93 rad/s): the reduced model's vibration of those modes, resolved undamped, rings for the
#: 100 s after the slew against the reference's (frequency 93.27 against the chain's 93.28
#: rad/s: a radian of phase in 100 s) (docs/simulator-notes.md).
STEP_PARTICIPATION_TOL = 0.02
#: The same for an input whose weight stays below a step's at every mode above the cut-off
#: (a 1-cos torque bang-bang, a rate or position servo's trapezoid through its loop).
#: 0.5 %: the campaign's smooth cases are accepted at 0.5 % of the peak (the bent elbow's
#: 33.9 rad/s rotor mode under a 1-cos of 1.73 s: weighted share 1.2 %, peak -0.77 % left
#: quasi-static, +0.03 % resolved); rate servos on trapezoids (weights 0.02-0.07 at
#: 30-40 rad/s) resolve at most one mode above 30 rad/s.
SMOOTH_PARTICIPATION_TOL = 0.005
#: The smaller of the two tolerances (the finest share the rule resolves; the excited modes
#: it cannot resolve are those of ``Simulator.unresolved_excited_modes``).
PARTICIPATION_TOL = SMOOTH_PARTICIPATION_TOL


def input_forces(model, theta, joints, load=None) -> np.ndarray:
    """Generalised forces (nq, ni) of the run's inputs at the joint angles ``theta``:
    a unit torque [N m] on the relative angle of each joint in ``joints`` (0..2), and
    the force ``load`` (2,) [N] at the payload centre (Shuttle frame) if given."""
    cols = []
    for j in sorted(set(int(j) for j in joints)):
        b = np.zeros(model.nq)
        b[model.layout.theta[j]] = 1.0
        cols.append(b)
    if load is not None and np.any(np.asarray(load, float) != 0.0):
        q0 = model.q_reference(theta)
        cols.append(model.point_jacobian(q0, "G").T @ np.asarray(load, float))
    return np.column_stack(cols) if cols else np.zeros((model.nq, 0))


def deflection_rows(model, theta) -> np.ndarray:
    """(2, nq): the payload centre's elastic deflection (relative to the rigid arm at
    the same joint angles) per unit of q, linearised at rest at ``theta`` [rad]."""
    q0 = model.q_reference(theta)
    C = np.array(model.point_jacobian(q0, "G"), dtype=float)
    C[:, :model.layout.nb + 3] = 0.0           # base pose and joint angles move the rigid arm
    return C


def participation(w, Phi, F, C) -> np.ndarray:
    """Shares (ni, n) in [0, 1] of each mode in each input's step response: the larger of
    its share in the payload deflection and in the strain energy (module docstring).

    w (n,) [rad/s], Phi (nq, n) mass-normalised columns, F (nq, ni) input forces, C (2, nq)
    deflection rows.  Rigid-body and mechanism modes have share 0."""
    w = np.asarray(w, float)
    flex = w > RIGID_FREQUENCY
    f = Phi.T @ F                                              # (n, ni) modal forces
    out = np.zeros((F.shape[1], len(w)))
    if not np.any(flex) or F.shape[1] == 0:
        return out
    wf = w[flex]
    defl = np.linalg.norm(C @ Phi[:, flex], axis=0)[:, None] * np.abs(f[flex]) / wf[:, None] ** 2
    energy = f[flex] ** 2 / wf[:, None] ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        sd = np.nan_to_num(defl / defl.sum(axis=0))
        se = np.nan_to_num(energy / energy.sum(axis=0))
    out[:, flex] = np.maximum(sd, se).T
    return out


def excited_modes(w, Phi, F, C, cutoff: float, tol=None, weights=None):
    """(excited (n,) bool, shares (n,)): the modes above ``cutoff`` [rad/s] to resolve so
    that, for every input, the weighted shares left unresolved above the cut-off sum to at
    most its tolerance (largest share first); ``shares``: each mode's largest weighted share
    over the inputs.  ``weights``: per input, None (1: a step) or its spectrum on
    SPECTRUM_GRID (:func:`input_spectrum`), which multiplies the shares at the modes'
    frequencies, normalised to a step's (at most STEP_WEIGHT).  ``tol``: one tolerance for
    every input, or None: STEP_PARTICIPATION_TOL for an input whose weight reaches a step's
    at a mode above the cut-off, SMOOTH_PARTICIPATION_TOL for the others."""
    S = participation(w, Phi, F, C)
    G = np.ones_like(S)
    if weights is not None:
        G = spectrum_weights(weights[:S.shape[0]], w)
    S = S * G
    excited = np.zeros(len(w), dtype=bool)
    above = np.asarray(w) >= cutoff
    for s, g in zip(S, G):
        s = np.where(above, s, 0.0)
        step = bool(np.any(g[above] >= STEP_WEIGHT))
        limit = tol if tol is not None else (STEP_PARTICIPATION_TOL if step else SMOOTH_PARTICIPATION_TOL)
        order = np.argsort(-s, kind="stable")
        left = float(s.sum())
        for k in order:
            if left <= limit:
                break
            excited[k] = True
            left -= s[k]
    shares = S.max(axis=0) if len(S) else np.zeros(len(w))
    return excited, shares


def basis_limit(arm) -> float:
    """Highest frequency [rad/s] worth resolving with the Craig-Bampton basis of the
    default cut-off: the lowest clamped-clamped mode of either link (396 rad/s for the
    shipped data set), which that basis holds only quasi-statically (its vibration above
    is not the arm's)."""
    b1 = float(fixed_interface_beta(1)[0])
    return min(b1 ** 2 * math.sqrt(EI / m) / L ** 2
               for L, m, EI in ((arm.L1, arm.m1, arm.EI1), (arm.L2, arm.m2, arm.EI2)))


def spectrum_weights(weights, w) -> np.ndarray:
    """(ni, n): each input's weight at the frequencies ``w`` (interpolated in log omega on
    SPECTRUM_GRID, continued flat below and as 1/omega above it; None: 1), normalised to a
    step's: at most STEP_WEIGHT."""
    w = np.asarray(w, float)
    out = np.ones((len(weights), len(w)))
    lw = np.log(np.clip(w, SPECTRUM_GRID[0], SPECTRUM_GRID[-1]))
    for i, W in enumerate(weights):
        if W is not None:
            out[i] = np.interp(lw, np.log(SPECTRUM_GRID), W) * np.minimum(1.0, SPECTRUM_GRID[-1] / np.maximum(w, 1e-300))
    return np.minimum(out, STEP_WEIGHT)


def resolver(model, theta, forces, cutoff: float, limit: float, unresolved: dict, weights=None):
    """The ``resolve`` argument of :func:`srms_core.sim.error_modes.linearised_modes`: the
    modes the inputs ``forces`` (nq, ni) excite above ``cutoff`` [rad/s] and below
    ``limit`` [rad/s] (a user's cap: ``limit = cutoff``, nothing is added).  The excited
    modes at or above ``limit`` are entered in ``unresolved`` (frequency rounded to
    0.1 rad/s -> largest share) when ``record`` is true."""
    C = deflection_rows(model, theta)

    def resolve(w, Phi, record=True):
        if forces.shape[1] == 0:
            return np.zeros(len(w), dtype=bool)
        excited, shares = excited_modes(w, Phi, forces, C, cutoff, weights=weights)
        if record:
            for k in np.flatnonzero(excited & (w >= limit)):
                key = round(float(w[k]), 1)
                unresolved[key] = max(unresolved.get(key, 0.0), float(shares[k]))
        return excited & (w < limit)
    return resolve


# -- the input's time content: the weight of each mode's share ----------------------------
#: Frequencies [rad/s] of an input's vibration spectrum (log-spaced, 2 % apart).
SPECTRUM_GRID = np.geomspace(10.0, 1.0e5, 466)
#: Profiles linear between their breaks (their spectrum is computed exactly from the breaks).
_LINEAR = ("Constant", "Table", "Ramp", "StepBangBang")
#: Above this many nodes (a long command file) the spectrum is not computed: weight 1
#: (every mode counts as excited by a step, the rule without the input's time content).
SPECTRUM_MAX_NODES = 20000
#: Sampling of the profiles not linear between breaks (1-cos): the spectrum is computed up to
#: SPECTRUM_SAMPLED_FACTOR / dt and continued above as 1/omega (a kink's content).
SPECTRUM_SAMPLED_FACTOR = 0.3
_SAMPLES = 8000


def profile_nodes(profile, t0: float, u_prev: float, horizon: float = 10.0):
    """(times (n,), values (n,)): the piecewise-linear form of ``profile`` from ``t0`` on,
    starting from ``u_prev`` (its value before t0: a repeated time is a jump), then the
    profile's values at and after each break; profiles not linear between breaks (those not
    in _LINEAR) are sampled between them (and ``horizon`` [s] past the last break)."""
    br = sorted(float(b) for b in profile.breaks if b > t0)
    t_end = br[-1] if br else t0
    linear = type(profile).__name__ in _LINEAR
    if linear:
        ts = np.array([t0] + br)
    else:
        t_end = t_end + (0.0 if br else horizon)
        ts = np.union1d(np.linspace(t0, t_end, _SAMPLES), br)
    jumps = {float(j) for j in profile.jumps}
    times, vals = [t0], [float(u_prev)]
    for t in ts:
        if t in jumps and t > t0:
            times.append(t)
            vals.append(float(profile(t - 1e-9 * max(1.0, abs(t)))))
        times.append(float(t))
        vals.append(float(profile(t)))
    return np.array(times), np.array(vals), (None if linear else (t_end - t0) / _SAMPLES)


def vibration_amplitude(times, values, w) -> np.ndarray:
    """(len(w),): the largest amplitude, over the signal's duration and after, of the
    vibration x - u of x'' + w^2 x = w^2 u(t) started at quasi-static rest (x = u(t_0^-),
    x' = 0), u piecewise linear through (times, values) (a repeated time: a jump), constant
    after.  Exact: each node adds the phasor -du + i ds/w (du, ds its jump of value and of
    slope) to the free vibration y - i y'/w, which turns at e^{i w t} in between."""
    t = np.asarray(times, float)
    u = np.asarray(values, float)
    h = np.diff(t)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.where(h > 0, np.diff(u) / np.where(h > 0, h, 1.0), 0.0)
    jump = np.where(h > 0, 0.0, np.diff(u))
    # node k (times t[k], k = 1..n-1 and t[0]): jump of the value at t[k] (segment k-1 has h = 0),
    # jump of the slope between the segments on either side
    s_left = np.concatenate([[0.0], slope])            # slope before node k
    s_right = np.concatenate([slope, [0.0]])           # after
    du = np.concatenate([[0.0], jump])
    ds = s_right - s_left
    # a zero-length segment (a jump) has slope 0: take the slopes of the segments around it
    zero = np.concatenate([[False], h == 0])
    for k in np.flatnonzero(zero):                     # few (the profile's jumps)
        ds[k] = 0.0
        ds[k - 1] = s_right[k] - s_left[k - 1]
    keep = (du != 0.0) | (ds != 0.0)
    tk, duk, dsk = t[keep] - t[0], du[keep], ds[keep]
    w = np.asarray(w, float)
    out = np.zeros(len(w))
    if len(tk) == 0:
        return out
    step = max(1, int(2_000_000 // len(tk)))
    for a in range(0, len(w), step):
        wc = w[a:a + step, None]
        P = np.cumsum(np.exp(-1j * wc * tk[None, :]) * (-duk[None, :] + 1j * dsk[None, :] / wc), axis=1)
        out[a:a + step] = np.abs(P).max(axis=1)
    return out


def input_spectrum(profile, mode: str, t0: float, tau_prev: float, inertia: float, params, j: int,
                   theta0: float = 0.0, rate0: float = 0.0, grid=SPECTRUM_GRID) -> np.ndarray:
    """Weights (len(grid),) of a drive's profile: the largest vibration amplitude of a mode of
    frequency grid[i] under the drive's torque (the shock-response spectrum of the residual,
    :func:`vibration_amplitude`) over the torque's largest magnitude, i.e. the mode's dynamic
    response relative to its static one: 1 for a step, up to 3 for a step bang-bang, decaying
    as 1/(omega T)^2..3 for a 1-cos of half-period T.  ``mode`` 'effort': the torque is the
    profile (from ``tau_prev`` [N m], the drive's torque before t0 [s]); 'velocity' / 'position'
    (rate servo Kv, PD Kp, Kd of ``params`` at joint j): the torque is the command filtered by
    the servo's loop about the joint's rigid ``inertia`` [kg m^2] (tau / r = gain J s^n /
    (J s^n + ...), a high-pass: above the loop's bandwidth the torque follows gain x command);
    theta0, rate0: the joint's angle and rate at t0.  Envelope over +-2 grid points (4 %:
    the reduced model's frequencies are not the arm's to better)."""
    grid = np.asarray(grid, float)
    if mode == "effort":
        t, u, dt = profile_nodes(profile, t0, tau_prev)
        if len(t) > SPECTRUM_MAX_NODES and dt is None:
            return np.ones(len(grid))
        scale, gain, H = float(np.max(np.abs(u))), 1.0, np.ones(len(grid))
    else:
        J = float(inertia)
        if mode == "velocity":
            kv = float(params.rate_gain[j])
            gain, r_prev = kv, rate0 + tau_prev / kv
            s = 1j * grid
            H = np.abs(J * s / (J * s + kv))
            # w' = kv/J (r - w), tau = kv (r - w): tau / r = kv J s / (J s + kv)
            loop = (np.array([[-kv / J]]), np.array([kv / J]), np.array([-kv]), kv)
            settle = 5.0 * J / kv
        else:
            kp, kd = float(params.position_kp[j]), float(params.position_kd[j])
            gain, r_prev = kp, theta0 + (tau_prev + kd * rate0) / kp
            s = 1j * grid
            H = np.abs(J * s ** 2 / (J * s ** 2 + kd * s + kp))
            # J th'' = kp (r - th) - kd th', tau = J th'': tau / r = kp J s^2 / (J s^2 + kd s + kp)
            loop = (np.array([[0.0, 1.0], [-kp / J, -kd / J]]), np.array([0.0, kp / J]), np.array([-kp, -kd]), kp)
            settle = 10.0 * J / kd + 10.0 * math.sqrt(J / kp)
        t, u, dt = profile_nodes(profile, t0, r_prev)
        if len(t) > SPECTRUM_MAX_NODES and dt is None:
            return np.ones(len(grid))
        scale = _loop_peak(t, u, r_prev, loop, settle, tau_prev)
    if scale <= 0.0:
        return np.zeros(len(grid))
    i = len(grid) if dt is None else max(1, int(np.searchsorted(grid, SPECTRUM_SAMPLED_FACTOR / dt)))
    amp = np.zeros(len(grid))
    amp[:i] = vibration_amplitude(t, u, grid[:i]) * gain * H[:i] / scale
    amp[i:] = amp[i - 1] * grid[i - 1] / grid[i:]      # sampled: above the sampling's reach, 1/omega
    env = amp.copy()
    for k in (1, 2):
        env[k:] = np.maximum(env[k:], amp[:-k])
        env[:-k] = np.maximum(env[:-k], amp[k:])
    return env


def _loop_peak(t, r, r_prev, loop, settle, tau_prev) -> float:
    """Largest |tau| of the servo loop (A, b, c, d: x' = A x + b dr, tau = tau_prev + c x + d dr)
    driven by the piecewise-linear command (t, r) less r_prev (evenly resampled, 4000 samples,
    held over each: jumps spread over one sample, for the peak only)."""
    A, b, c, d = loop
    t0, t1 = float(t[0]), float(t[-1]) + settle
    n = 4000
    tt = np.linspace(t0, t1, n)
    ti, ri = np.unique(t[::-1], return_index=True)     # a jump at a node: its later value
    rr = np.interp(tt, ti, r[::-1][ri]) - r_prev
    h = (t1 - t0) / (n - 1)
    k = len(b)
    E = scipy.linalg.expm(np.block([[A, b[:, None]], [np.zeros((1, k + 1))]]) * h)
    Ad, Bd = E[:k, :k], E[:k, k]
    x = np.zeros(k)
    peak = abs(tau_prev + d * rr[0])
    for rn in rr[:-1]:
        x = Ad @ x + Bd * rn
        peak = max(peak, abs(tau_prev + c @ x + d * rn))
    return float(peak)
