"""Input shapers: impulse trains whose convolution with a command leaves no residual vibration
of the modes they were designed for.

A shaper is a train of n impulses A_i at times t_i (t_1 = 0, sum A_i = 1, all A_i > 0, so the
shaped command reaches the same end point and stays within the base command's limits).  For a
mode of natural frequency omega and damping ratio zeta (damped frequency omega_d = omega
sqrt(1 - zeta^2)) the residual vibration after the last impulse, relative to that of a single
unit impulse, is (Singer & Seering 1990, Eq. 3)

    V(omega, zeta) = exp(-zeta omega t_n) sqrt(C^2 + S^2),
    C = sum_i A_i exp(zeta omega t_i) cos(omega_d t_i),   S = ... sin(omega_d t_i).

With K = exp(-zeta pi / sqrt(1 - zeta^2)) and T_d = 2 pi / omega_d (the damped period):

* **ZV** (zero vibration; Singer & Seering 1990): V = 0 at the design mode,
  A = [1, K] / (1 + K), t = [0, T_d / 2];
* **ZVD** (zero vibration and derivative; Singer & Seering 1990): also dV/domega = 0,
  A = [1, 2K, K^2] / (1 + K)^2, t = [0, T_d / 2, T_d];
* **EI** (extra-insensitive; Singhose, Seering & Singer 1994/1996): the residual equals a
  tolerance V_tol at the design mode with zero slope there and vanishes at one frequency on
  either side, which widens the band where it is <= V_tol.  Undamped: A = [(1 + V_tol) / 4,
  (1 - V_tol) / 2, (1 + V_tol) / 4], t = [0, T / 2, T].  Damped: solved (least squares, to 1e-10)
  for A_1, A_3, t_2, t_3 and the two zeros, from Singhose's curve fits (W. Singhose, "Command
  shaping for flexible systems: a review of the first 50 years", Int. J. Precis. Eng. Manuf. 10
  (2009), Table 1).  By default V_tol bounds :func:`relative_residual` R = V exp(zeta omega t_n),
  the residual against the *unshaped move's at the same time*: Singer's V compares with an
  impulse at t_n and so credits a shaper with the mode's decay during its own delay (the rate
  servo's pole, zeta 0.185: R = 3.3 V after one period; Singhose's EI, ``relative_to='impulse'``,
  leaves 0.148 of the unshaped residual on that arm 10 % off at V_tol = 0.05, the R-held EI 0.004,
  docs/shaping.md);
* **convolution** (:func:`convolve`) of single-mode shapers (Singer & Seering 1990, Sec. 4):
  V of the product is the product of the V's, so every mode's condition holds; it lasts the sum
  of the shapers' durations (the shorter simultaneous train: :mod:`srms_core.shaping.multimode`);
* **band cascade** (:func:`band_shaper`): single-mode shapers at several frequencies spread
  over a frequency band, convolved, until R <= a target over the whole band (for a band the
  design frequency moves through: a slew along which the mode changes, or a calibration's
  spread).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ..model.validation import choice, integer, number

__all__ = ["Shaper", "zv", "zvd", "ei", "convolve", "residual", "relative_residual", "single_mode", "band_shaper",
           "SHAPERS", "EI_REFERENCES", "DEFAULT_VIBRATION_TOLERANCE", "MAX_CASCADE", "check_vibration_tolerance"]

#: Single-mode shaper kinds.
SHAPERS = ("zv", "zvd", "ei")
#: Default vibration tolerance V_tol of EI and of the band designs: the residual 5 % of the unshaped
#: one, the acceptance level of issue 20 (docs/shaping.md).
DEFAULT_VIBRATION_TOLERANCE = 0.05
#: Most single-mode shapers a band cascade may convolve (each adds half a period or more).
MAX_CASCADE = 8
#: Impulses closer than this [s] are merged (a convolution's coincident impulses).
MERGE_TIME = 1e-9


@dataclass(frozen=True)
class Shaper:
    """An impulse train: ``times`` (n,) [s] from 0, ``amplitudes`` (n,) summing to 1, and the
    modes it was designed for, ``designed`` [(kind, omega [rad/s], zeta)]."""

    times: np.ndarray
    amplitudes: np.ndarray
    designed: tuple = ()

    @property
    def duration(self) -> float:
        """Time of the last impulse [s]: what the shaper adds to a move."""
        return float(self.times[-1])

    def residual(self, omega, zeta: float = 0.0) -> np.ndarray:
        """V at frequencies ``omega`` [rad/s] (array) and damping ratio ``zeta`` (:func:`residual`)."""
        return residual(self.times, self.amplitudes, omega, zeta)

    def relative_residual(self, omega, zeta: float = 0.0) -> np.ndarray:
        """R at ``omega`` [rad/s]: the residual against the unshaped move's (:func:`relative_residual`)."""
        return relative_residual(self.times, self.amplitudes, omega, zeta)

    def to_dict(self) -> dict:
        return {"times_s": [float(t) for t in self.times], "amplitudes": [float(a) for a in self.amplitudes],
                "duration_s": self.duration,
                "designed": [{"kind": k, "omega_rad_s": float(w), "zeta": float(z)} for k, w, z in self.designed]}


def check_vibration_tolerance(v, name: str = "vibration tolerance V") -> float:
    """V_tol in (0, 1), or ValueError naming it (``name``: as the caller's user knows it)."""
    return number(name, v, 0.0, 1.0, low_open=True, high_open=True, unit="1")


def _mode(omega, zeta):
    omega = number("shaper frequency omega", omega, 0.0, 1e9, low_open=True, unit="rad/s")
    zeta = number("shaper damping ratio zeta", zeta, 0.0, 1.0, high_open=True, unit="1")
    return omega, zeta, omega * math.sqrt(1.0 - zeta * zeta)


def residual(times, amplitudes, omega, zeta: float = 0.0) -> np.ndarray:
    """Residual vibration V (Singer & Seering 1990) of the impulses at ``omega`` (array) [rad/s]."""
    t = np.asarray(times, float)
    a = np.asarray(amplitudes, float)
    w = np.atleast_1d(np.asarray(omega, float))[:, None]
    wd = w * math.sqrt(1.0 - zeta * zeta)
    e = np.exp(zeta * w * (t - t[-1]))
    c = (a * e * np.cos(wd * t)).sum(axis=1)
    s = (a * e * np.sin(wd * t)).sum(axis=1)
    return np.hypot(c, s)


def zv(omega: float, zeta: float = 0.0) -> Shaper:
    """ZV shaper of one mode (module docstring)."""
    omega, zeta, wd = _mode(omega, zeta)
    K = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
    return Shaper(np.array([0.0, math.pi / wd]), np.array([1.0, K]) / (1.0 + K), (("zv", omega, zeta),))


def zvd(omega: float, zeta: float = 0.0) -> Shaper:
    """ZVD shaper of one mode (module docstring)."""
    omega, zeta, wd = _mode(omega, zeta)
    K = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
    return Shaper(np.array([0.0, math.pi / wd, 2.0 * math.pi / wd]), np.array([1.0, 2.0 * K, K * K]) / (1.0 + K) ** 2,
                  (("zvd", omega, zeta),))


def relative_residual(times, amplitudes, omega, zeta: float = 0.0) -> np.ndarray:
    """Residual vibration of the impulses at ``omega`` (array) [rad/s] relative to that of the
    unshaped command *at the same time* after the last impulse (the measure of issue 20's
    acceptance: both moves' residual over one window after the shaped move):

        R = |sum_i A_i exp(-lambda t_i)| = V exp(zeta omega t_n),  lambda = -zeta omega + i omega_d.

    Singer and Seering's V compares with a unit impulse at t_n instead, so it credits the shaper
    with the mode's decay during its own delay: for zeta 0.185 and t_n one damped period R = 3.3 V."""
    return residual(times, amplitudes, omega, zeta) * np.exp(zeta * np.atleast_1d(np.asarray(omega, float))
                                                             * float(np.asarray(times, float)[-1]))


#: EI references: 'unshaped' (V_tol bounds :func:`relative_residual`) or 'impulse' (V_tol bounds
#: Singer and Seering's V, Singhose's damped EI).
EI_REFERENCES = ("unshaped", "impulse")


def _ei_equations(x, omega, zeta, vtol, Td, delayed):
    """EI conditions of x = (A_1, A_3, t_2 / T_d, t_3 / T_d, omega_lo / omega, omega_hi / omega):
    the residual (R, or V with ``delayed``) equals V_tol with zero slope at ``omega``, and the
    impulses cancel at omega_lo and omega_hi (Re, Im of sum_i A_i exp(-lambda t_i) = 0)."""
    a = np.array([x[0], 1.0 - x[0] - x[1], x[1]])
    t = np.array([0.0, x[2], x[3]]) * Td
    mu = -zeta + 1j * math.sqrt(1.0 - zeta * zeta)                   # lambda = mu omega
    ref = t[2] if delayed else 0.0
    c = np.sum(a * np.exp(-mu * omega * (t - ref)))
    dc = np.sum(a * -mu * (t - ref) * np.exp(-mu * omega * (t - ref)))
    lo, hi = (np.sum(a * np.exp(-mu * omega * r * t)) for r in x[4:])
    return np.array([abs(c) - vtol, omega * np.real(np.conj(c) * dc) / abs(c), lo.real, lo.imag, hi.real, hi.imag])


def _ei_starts(zeta, V):
    """Starting points of the EI solve: Singhose's damped fits (2009, Table 1; zeta <= 0.3, V <= 0.15),
    then the undamped EI weighted as ZVD's, with the undamped zeros cos(pi r) = -(1 - V)/(1 + V)."""
    z = zeta
    r = math.acos(-(1.0 - V) / (1.0 + V)) / math.pi
    a1 = 0.24968 + 0.24961 * V + 0.80008 * z + 1.23328 * V * z + 0.49599 * z**2 + 3.17316 * V * z**2
    a3 = 0.25149 + 0.21474 * V - 0.83249 * z + 1.41498 * V * z + 0.85181 * z**2 - 4.90094 * V * z**2
    t2 = (0.49990 + 0.46159 * V * z + 4.26169 * V * z**2 + 1.75113 * V * z**3 + 8.57843 * V**2 * z
          - 108.644 * V**2 * z**2 + 336.989 * V**2 * z**3)
    K = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
    w = np.array([(1 + V) / 4, (1 - V) / 2 * K, (1 + V) / 4 * K * K])
    return [(a1, a3, t2, 1.0, r, 2.0 - r), (w[0] / w.sum(), w[2] / w.sum(), 0.5, 1.0, r, 2.0 - r)]


def ei(omega: float, zeta: float = 0.0, vtol: float = DEFAULT_VIBRATION_TOLERANCE,
       relative_to: str = "unshaped") -> Shaper:
    """EI shaper of one mode with vibration tolerance ``vtol`` in (0, 1): three impulses whose
    residual equals V_tol with zero slope at ``omega`` and vanishes at one frequency on either side
    (module docstring), solved for all four unknowns (A_1, A_3, t_2, t_3) and the two zeros.
    ``relative_to``: 'unshaped' (default), V_tol bounds :func:`relative_residual`, the residual
    against the unshaped move's at the same time; 'impulse': Singer and Seering's V (Singhose's
    EI).  Both are Singhose's undamped EI at zeta = 0."""
    omega, zeta, wd = _mode(omega, zeta)
    V = check_vibration_tolerance(vtol)
    choice("EI relative_to", relative_to, EI_REFERENCES)
    Td = 2.0 * math.pi / wd
    delayed = relative_to == "impulse"
    for x0 in _ei_starts(zeta, V * (1.0 if delayed else math.exp(-zeta * omega * Td))):
        sol = scipy.optimize.least_squares(_ei_equations, x0, args=(omega, zeta, V, Td, delayed),
                                           xtol=1e-15, ftol=1e-15, gtol=1e-15)
        x, f = sol.x, sol.fun
        a = np.array([x[0], 1.0 - x[0] - x[1], x[1]])
        if (np.max(np.abs(f)) <= 1e-10 and np.all(a > 0) and 0.0 < x[2] < x[3]
                and 0.0 < x[4] < 1.0 < x[5]):
            return Shaper(np.array([0.0, x[2], x[3]]) * Td, a, (("ei", omega, zeta),))
    raise ValueError(f"vibration tolerance V = {V:g} with zeta = {zeta:g}: no EI shaper with positive "
                     f"impulses found (conditions off by {np.max(np.abs(f)):.1e}); choose a smaller V or ZVD")


def single_mode(kind: str, omega: float, zeta: float = 0.0, vtol: float = DEFAULT_VIBRATION_TOLERANCE) -> Shaper:
    """The ``kind`` ('zv', 'zvd', 'ei') shaper of one mode."""
    choice("shaper", kind, SHAPERS)
    return ei(omega, zeta, vtol) if kind == "ei" else (zv if kind == "zv" else zvd)(omega, zeta)


def convolve(*shapers: Shaper) -> Shaper:
    """The convolution of shapers (multi-mode shaper): impulses at all sums of times, amplitudes
    the products; coincident impulses merged."""
    if not shapers:
        raise ValueError("convolve needs at least one shaper")
    t, a = np.zeros(1), np.ones(1)
    designed = ()
    for s in shapers:
        t = (t[:, None] + s.times[None, :]).ravel()
        a = (a[:, None] * s.amplitudes[None, :]).ravel()
        order = np.argsort(t, kind="stable")
        t, a = t[order], a[order]
        keep = np.concatenate([[True], np.diff(t) > MERGE_TIME])
        groups = np.cumsum(keep) - 1
        a = np.bincount(groups, weights=a)
        t = t[keep]
        designed += s.designed
    return Shaper(t, a / a.sum(), designed)


def band_shaper(kind: str, omega_lo: float, omega_hi: float, zeta: float = 0.0,
                target: float = DEFAULT_VIBRATION_TOLERANCE, vtol: float | None = None,
                samples: int = 64) -> Shaper:
    """The shortest cascade of ``kind`` shapers at n = 1, 2, ... frequencies spread evenly over
    [omega_lo, omega_hi] [rad/s] (n = 1: the band's centre; n > 1: the band's ends and between)
    whose residual R (:func:`relative_residual`) is <= ``target`` at ``samples`` frequencies across the band; ValueError
    naming the band if MAX_CASCADE do not reach it.  ``vtol``: EI's tolerance (default
    ``target``)."""
    choice("shaper", kind, SHAPERS)
    lo = number("band omega_lo", omega_lo, 0.0, 1e9, low_open=True, unit="rad/s")
    hi = number("band omega_hi", omega_hi, lo, 1e9, unit="rad/s")
    target = check_vibration_tolerance(target)
    samples = integer("band samples", samples, 2, 10_000)
    vtol = target if vtol is None else check_vibration_tolerance(vtol)
    grid = np.linspace(lo, hi, samples)
    best = None
    for n in range(1, MAX_CASCADE + 1):
        if n == 1:
            freqs = [0.5 * (lo + hi)]
        else:                            # the band's ends pulled in by a quarter spacing
            step = (hi - lo) / n
            freqs = list(np.linspace(lo + step / 2, hi - step / 2, n))
        s = convolve(*[single_mode(kind, w, zeta, vtol) for w in freqs])
        worst = float(s.relative_residual(grid, zeta).max())
        if best is None or worst < best[1]:
            best = (s, worst)
        if worst <= target or hi == lo:
            return s
    raise ValueError(f"frequency band [{lo:.4g}, {hi:.4g}] rad/s: {MAX_CASCADE} {kind} shapers leave "
                     f"R = {best[1]:.3g} > {target:g}; widen the vibration tolerance or use ei")
