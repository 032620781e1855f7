"""Shaper design for a released joint's drive: which modes, which shaper, over which band.

1. **Modes** (:func:`srms_core.shaping.participation.mode_participation`): the vibration modes of the
   arm under the joint's drive at the start of the move; the first ``modes`` of them (ascending)
   whose share of the joint's static compliance is at least :data:`PARTICIPATION_TOL` somewhere
   along the path are shaped.  None: ValueError (the drive excites only rigid-body/mechanism
   motion, nothing to shape).
2. **Band** of each shaped mode: its frequency along the planned path (the joint swept over
   ``slew_deg`` from the start, sampled every :data:`PATH_STEP_DEG`; the k-th mode taken at each
   angle), widened by the relative frequency ``spread`` (e.g. from a calibration) on either
   side: [omega_min (1 - spread), omega_max (1 + spread)].
3. **Shaper** per mode: a band of zero width gets the single-mode ``kind`` shaper at the mode's
   damped frequency and damping ratio; a band, the shortest cascade of ``kind`` shapers that keeps
   the residual against the unshaped move's R <= ``target`` over it
   (:func:`srms_core.shaping.shapers.band_shaper`).  ``kind='auto'``: the shortest of the ZV, ZVD
   and EI designs that meet ``target`` over the band (no band: ZV; a few per cent of spread: ZVD
   or EI; wider: a cascade).
4. **Combination**: the modes' ZV / ZVD factors (single-mode shapers and the members of band
   cascades) are solved together as one simultaneous train
   (:func:`srms_core.shaping.multimode.simultaneous_shaper`; EI factors convolved with it),
   kept if it is shorter than the convolution of the modes' shapers and keeps V <= ``target``
   over every band; otherwise the convolution, with a warning saying why.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.arm import ArmModel
from ..model.validation import choice, integer, number
from ..modes.craig_bampton import DEFAULT_MAX_FREQUENCY
from ..reduced.joints import DriveParams, check_joint
from ..sim.settings import SimulatorSettings
from .multimode import MULTI_KINDS, simultaneous_shaper
from .participation import mode_participation, reduced_model
from .profile import ShapedProfile
from .shapers import (DEFAULT_VIBRATION_TOLERANCE, SHAPERS, Shaper, band_shaper, check_vibration_tolerance,
                      convolve, single_mode)
from .verification import UNVERIFIED, verify_candidates

__all__ = ["ShaperDesign", "design_shaper", "combine_shapers", "BAND_SAMPLES", "BAND_MARGIN", "planned_slew_deg", "simulation_shaper", "verified_design", "PARTICIPATION_TOL", "PATH_STEP_DEG", "KINDS", "MAX_SPREAD"]

#: Shaper kinds of :func:`design_shaper`.
KINDS = SHAPERS + ("auto",)
#: Modes with at least this share of the joint's static compliance are shaped.  0.1 %: the
#: elbow's first mode of 1-0-1 at theta2 = 0 carries 0.45 % (fixed base) against 99 % of the
#: 14.9 rad/s mode, yet it dominates the residual of smooth slews (the profile's spectrum falls
#: as omega^-3, 1e-3 of it at 14.9 rad/s for a 10 s half period); the modes below 0.1 % (the
#: elbow servo's 1.02 rad/s pole, 0.015 %) left their residual below 1e-3 of the slews' in the
#: tests (test/test_shaping.py).
PARTICIPATION_TOL = 1e-3
#: Joint-angle step [deg] of the path sampling.
PATH_STEP_DEG = 5.0
#: Largest relative frequency spread accepted (a band to 0 rad/s cannot be shaped).
MAX_SPREAD = 0.5
#: Frequencies across a band where a combined shaper's V is checked (as band_shaper's default).
BAND_SAMPLES = 64
#: The simultaneous LP's bound on V over a band, a fraction of the target (room for the polish).
BAND_MARGIN = 0.8


@dataclass
class ShaperDesign:
    """A designed shaper and what it covers.

    shaper : Shaper (the simultaneous train or the convolution of the modes' shapers)
    modes : list of dict, one per shaped mode: index (0-based among the vibration modes),
        omega / zeta / share at the start, band [lo, hi] [rad/s], kind, shaper (its dict)
    participation : list of dict, the vibration modes at the start (ModeParticipation.to_dict)
    joint (0..2), drive, kind (requested), vibration_tolerance, target, spread, slew_deg
    combination : 'simultaneous' or 'convolution'; convolution_time : the convolution's duration [s]
    verification : dict, verified (bool) and, when simulated (:func:`verified_design`), the candidates
        checked and their simulated residual ratios; otherwise the reason it is not
    """

    shaper: Shaper
    modes: list
    participation: list
    joint: int
    drive: str
    kind: str
    vibration_tolerance: float
    target: float
    spread: float
    slew_deg: float
    warnings: list = field(default_factory=list)
    combination: str = "convolution"
    convolution_time: float = 0.0
    verification: dict = field(default_factory=lambda: {"verified": False, "reason": UNVERIFIED, "checked": []})

    @property
    def added_time(self) -> float:
        """Time the shaper adds to the move [s] (its last impulse)."""
        return self.shaper.duration

    @property
    def lowest_period(self) -> float:
        """Damped period 2 pi / omega_d [s] of the lowest shaped mode at the start."""
        m = self.modes[0]
        return 2.0 * np.pi / (m["omega_rad_s"] * np.sqrt(1.0 - m["zeta"] ** 2))


def _path_angles(theta0, joint, slew_deg):
    n = max(2, int(np.ceil(abs(slew_deg) / PATH_STEP_DEG)) + 1) if slew_deg else 1
    out = []
    for a in np.linspace(0.0, slew_deg, n):
        th = list(theta0)
        th[joint] += float(a)
        out.append(tuple(th))
    return out


def design_shaper(arm: ArmModel, joint: int, kind: str = "auto", drive: str = "velocity", modes: int = 3, *,
                  vibration_tolerance: float = DEFAULT_VIBRATION_TOLERANCE,
                  target: float = DEFAULT_VIBRATION_TOLERANCE, spread: float = 0.0, slew_deg: float = 0.0,
                  damping_ratio: float = 0.0, drive_params: DriveParams | None = None,
                  max_frequency: float = DEFAULT_MAX_FREQUENCY) -> ShaperDesign:
    """Design the shaper of joint ``joint`` (0..2, released in ``arm``) under ``drive`` (see the
    module docstring).

    Parameters
    ----------
    kind : 'zv', 'zvd', 'ei' or 'auto'
    modes : int >= 1, the most modes shaped (the first ``modes`` vibration modes are candidates)
    vibration_tolerance : EI's V_tol in (0, 1)
    target : residual R (against the unshaped move's) a band design keeps over its band, in (0, 1)
    spread : relative frequency uncertainty in [0, MAX_SPREAD]
    slew_deg : planned motion of the joint [deg] (0: a design at the start only)
    damping_ratio, drive_params, max_frequency : the simulator's
    """
    j = check_joint(joint)
    choice("shaper", kind, KINDS)
    n_modes = integer("--modes", modes, 1, 40)
    vtol = check_vibration_tolerance(vibration_tolerance)
    target = number("target residual", target, 0.0, 1.0, low_open=True, high_open=True, unit="1")
    spread = number("frequency spread", spread, 0.0, MAX_SPREAD, unit="1")
    slew_deg = number("slew_deg", slew_deg, -360.0, 360.0, unit="deg")
    model = reduced_model(arm, max_frequency)
    kw = dict(damping_ratio=damping_ratio, drive_params=drive_params, max_frequency=max_frequency, model=model)
    along = [mode_participation(arm, j, drive, th, **kw)[:n_modes] for th in _path_angles(arm.theta_deg, j, slew_deg)]
    start = along[0]
    n = min(len(p) for p in along)
    shaped, shapers = [], []
    for k in range(n):
        share = max(p[k].share for p in along)
        if share < PARTICIPATION_TOL:
            continue
        w = [p[k].omega for p in along]
        lo, hi = min(w) * (1.0 - spread), max(w) * (1.0 + spread)
        zeta = start[k].zeta
        candidates = SHAPERS if kind == "auto" else (kind,)
        best = None
        for c in candidates:
            try:
                s = (single_mode(c, start[k].omega, zeta, vtol) if hi == lo else
                     band_shaper(c, lo, hi, zeta, target, vtol if c == "ei" else None))
            except ValueError:
                if kind != "auto":
                    raise
                continue
            if best is None or s.duration < best[1].duration:
                best = (c, s)
        if best is None:
            raise ValueError(f"mode {k + 1} ({start[k].omega:.4g} rad/s): band [{lo:.4g}, {hi:.4g}] rad/s cannot "
                             f"be kept below V = {target:g} by {', '.join(SHAPERS)} cascades")
        shapers.append(best[1])
        shaped.append({"index": k, "omega_rad_s": start[k].omega, "zeta": zeta, "share": start[k].share,
                       "max_share_along_path": share, "band_rad_s": [lo, hi], "kind": best[0],
                       "shaper": best[1].to_dict()})
    if not shaped:
        first = ", ".join(f"{p.omega:.4g} rad/s {p.share:.1e}" for p in start) or "none"
        raise ValueError(f"joint {j + 1} ({drive} drive) in {arm.joints_label}: no vibration mode among the first "
                         f"{n_modes} has a participation >= {PARTICIPATION_TOL:g} (modes: {first}); the drive "
                         f"excites only rigid-body/mechanism motion: nothing to shape")
    combined, how, notes = combine_shapers(shapers, shaped, target)
    return ShaperDesign(combined, shaped, [p.to_dict() for p in start], j, drive, kind, vtol, target,
                        spread, slew_deg, notes, how, convolve(*shapers).duration)


def combine_shapers(shapers, modes, target: float = DEFAULT_VIBRATION_TOLERANCE):
    """(Shaper, 'simultaneous' or 'convolution', warnings) of the modes' ``shapers`` (step 4 of
    the module docstring); ``modes``: dicts with ``band_rad_s``, ``zeta``, ``omega_rad_s``."""
    conv = convolve(*shapers)
    is_linear = [all(k in MULTI_KINDS for k, _, _ in s.designed) for s in shapers]
    linear = [s for s, lin in zip(shapers, is_linear) if lin]
    others = [s for s, lin in zip(shapers, is_linear) if not lin]
    factors = tuple(f for s in linear for f in s.designed)
    if len(factors) < 2:
        return conv, "convolution", []
    bands = [(np.linspace(*m["band_rad_s"], BAND_SAMPLES), m["zeta"]) for m in modes
             if m["band_rad_s"][1] > m["band_rad_s"][0]]
    # the zeros alone; if V exceeds the target in a band, the LP with V <= BAND_MARGIN target at 17,
    # then at all 64, of the band's frequencies
    rounds = [[]] + ([[(w[::step], z, BAND_MARGIN * target) for w, z in bands] for step in (4, 1)] if bands else [])
    for lp_bands in rounds:
        r = simultaneous_shaper(factors, bands=lp_bands)
        if not r.simultaneous:
            note = f"multi-mode shaper: {r.note}"
            continue
        out = convolve(r.shaper, *others) if others else r.shaper
        worst = max([float(out.residual(w, z).max()) for w, z in bands] + [0.0])
        if worst <= target + 1e-9:
            return (out, "simultaneous", []) if out.duration < conv.duration else (conv, "convolution", [])
        note = (f"multi-mode shaper: the simultaneous train ({out.duration:.4g} s) leaves V = {worst:.3g} > "
                f"{target:g} in a mode's band")
    return conv, "convolution", [f"{note}; the convolution ({conv.duration:.4g} s) is used"]


def planned_slew_deg(arm: ArmModel, joint: int, drive: str, profile, t_end: float,
                     max_frequency: float = DEFAULT_MAX_FREQUENCY) -> float:
    """The joint's motion [deg] a command ``profile`` plans up to ``t_end`` [s], rigid arm:
    'velocity': the integral of the rate command; 'effort': the double integral of the torque
    over the joint's effective rigid inertia at the start, 1 / (M_rr^-1)_jj (M_rr: the mass
    matrix of the Shuttle pose and joint angles, the other joints held by their brakes; the
    free base's reaction included); 'position': the final setpoint minus the start angle.
    A released joint's simulated angle swings about the 'effort' plan with the undamped modes
    (0.47 deg about 0.91 in the seeded shoulder slew) and, with a large swing, drifts off it
    (the large motion's; the multibody reference's too): docs/shaping.md, the released joint's
    angle."""
    j = check_joint(joint)
    t_end = number("t_end", t_end, 0.0, 1e7, low_open=True, unit="s")
    if drive == "position":
        return float(np.degrees(profile(t_end)) - arm.theta_deg[j])
    t = np.linspace(0.0, t_end, 4001)
    v = np.array([profile(x) for x in t])
    if drive == "velocity":
        return float(np.degrees(np.trapezoid(v, t)))
    model = reduced_model(arm, max_frequency)
    _, M = model.linearise(np.radians(arm.theta_deg))
    lay = model.layout
    rigid = list(range(lay.nb)) + [int(lay.theta[k]) for k in range(3) if not arm.locked[k]]
    Mrr = M[np.ix_(rigid, rigid)]
    inv = np.linalg.inv(Mrr)[rigid.index(int(lay.theta[j]))][rigid.index(int(lay.theta[j]))]
    rate = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))]) * inv
    return float(np.degrees(np.trapezoid(rate, t)))


def verified_design(arm: ArmModel, joint: int, drive: str, profile, t_move: float, modes: int = 3, *,
                    settings=None, vibration_tolerance: float = DEFAULT_VIBRATION_TOLERANCE,
                    target: float = DEFAULT_VIBRATION_TOLERANCE, spread: float = 0.0, slew_deg: float = 0.0,
                    damping_ratio: float = 0.0, drive_params: DriveParams | None = None,
                    max_frequency: float = DEFAULT_MAX_FREQUENCY) -> ShaperDesign:
    """``auto`` verified by simulation (:mod:`srms_core.shaping.verification`): the candidates are the
    predicted ``auto`` design and the ZV, ZVD and EI designs over the same band (duplicates dropped),
    labelled by their modes' kinds; the move ``profile`` (ending at ``t_move`` [s]) runs on
    ``Simulator(arm, settings=settings)``, unshaped and with the candidates in order of added time;
    the first with a simulated residual ratio <= ``target`` is returned (else the lowest, with a
    warning), its ``verification`` the candidates checked and their ratios."""
    kw = dict(vibration_tolerance=vibration_tolerance, target=target, spread=spread, slew_deg=slew_deg,
              damping_ratio=damping_ratio, drive_params=drive_params, max_frequency=max_frequency)
    if settings is None:     # as a default simulate run: at the default cut-off the resolved modes follow the inputs
        settings = SimulatorSettings(damping_ratio=damping_ratio, drive_params=drive_params,
                                     max_frequency=None if max_frequency == DEFAULT_MAX_FREQUENCY else max_frequency)
    candidates, seen = [], set()
    for kind in ("auto",) + SHAPERS:
        d = design_shaper(arm, joint, kind, drive, modes, **kw)
        label = "+".join(m["kind"] for m in d.modes)
        if label not in seen:
            seen.add(label)
            candidates.append((label, d))
    i, doc = verify_candidates(arm, joint, drive, profile, t_move, candidates, target, settings)
    d = candidates[i][1]
    d.kind, d.verification = "auto", doc
    if doc["warning"]:
        d.warnings.append(doc["warning"])
    return d


def simulation_shaper(arm: ArmModel, joint: int, drive: str, profile, t_move: float, kind: str, modes: int = 3, *,
                      vibration_tolerance: float = DEFAULT_VIBRATION_TOLERANCE, damping_ratio: float = 0.0,
                      max_frequency: float = DEFAULT_MAX_FREQUENCY, drive_params: DriveParams | None = None,
                      settings=None):
    """(ShapedProfile, JSON-ready summary) of ``simulate --shaper``: ``profile`` of joint ``joint``
    (0..2) convolved with the shaper designed over the path it plans up to ``t_move`` [s];
    ``kind='auto'`` verified on ``Simulator(arm, settings=settings)`` (:func:`verified_design`;
    ``settings`` a SimulatorSettings, the run's, default SimulatorSettings())."""
    slew = planned_slew_deg(arm, joint, drive, profile, t_move, max_frequency)
    kw = dict(vibration_tolerance=vibration_tolerance, slew_deg=slew, damping_ratio=damping_ratio,
              max_frequency=max_frequency, drive_params=drive_params)
    if kind == "auto":
        d = verified_design(arm, joint, drive, profile, t_move, modes, settings=settings, **kw)
    else:
        d = design_shaper(arm, joint, kind, drive, modes, **kw)
        d.verification = {"verified": False, "checked": [],
                          "reason": f"shaper {kind!r} as requested: only 'auto' is verified by simulation"}
    keys = ("index", "omega_rad_s", "zeta", "share", "band_rad_s", "kind")
    return ShapedProfile(profile, d.shaper), {
        "shaper": kind, "joint": joint + 1, "drive": drive, "planned_slew_deg": slew,
        "vibration_tolerance": d.vibration_tolerance, "impulses": d.shaper.to_dict(),
        "modes_shaped": [{k: m[k] for k in keys} for m in d.modes], "added_time_s": d.added_time,
        "combination": d.combination, "move_end_s": float(t_move + d.added_time), "verification": d.verification,
        "warnings": list(d.warnings)}
