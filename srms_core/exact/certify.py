"""Certified numerics of the full model: a mode count whose every sign is checked,
the check of each root against the count, the declared parameter domain, and the
time bound of one computation.

A natural frequency is *certified* when the Wittrick-Williams count, evaluated at
omega (1 - DELTA) and omega (1 + DELTA), brackets it (J(lo) <= index < J(hi)) and both
counts are *reliable*: every eigenvalue of the scaled dynamic stiffness is farther from
zero than a bound on its rounding error, and no member sits within rounding of one of
its clamped-clamped frequencies (where J0 steps).  The rounding bound of eigenvalue
lambda_i with unit eigenvector x_i is ``MARGIN eps (|x_i|^T H |x_i| + ||A||_2)``, H the
entrywise sum of the magnitudes of every term of the matrix (:meth:`FullModel.bound`):
it grows where large terms cancel, as the rigid motion of a very stiff link does in
absolute coordinates or the motion of a very heavy payload in relative ones.  When the
default coordinates cannot give a reliable count, the coordinate variants of
:mod:`srms_core.exact.system_matrix` are tried (congruent matrices: the same count).

The declared domain (:data:`DOMAIN`, documented in msg_docs/model.md) is where these
checks have been exercised (test/test_certify.py, bench/bench_certify.py); outside it a
result is never reported as checked.
"""
from __future__ import annotations

import contextlib
import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..model.arm import ArmModel
from .beam import nu_of
from .system_matrix import ABSOLUTE, RELATIVE, FullModel

__all__ = ["NumericalError", "Counter", "Certificate", "DOMAIN", "domain_warnings", "DELTA",
           "TIME_LIMIT", "VARIANTS", "excerpt_number"]

EPS = float(np.finfo(float).eps)
#: Safety factor on the rounding bound of an eigenvalue.
MARGIN = 8.0
#: Relative half-width of the count check around each root.
DELTA = 1e-8
#: Default time bound of one frequency or mode computation [s].
TIME_LIMIT = 20.0

#: Declared domain: name -> (low, high) inclusive, SI units (float3: each element).
DOMAIN: dict[str, tuple[float, float]] = {
    "link1.length": (1e-2, 1e3), "link2.length": (1e-2, 1e3),
    "link1.mass_per_length": (1e-2, 1e4), "link2.mass_per_length": (1e-2, 1e4),
    "link1.flexural_rigidity": (1.0, 1e30), "link2.flexural_rigidity": (1.0, 1e30),
    "end_effector.length": (0.0, 1e3), "payload.offset": (0.0, 1e3), "shuttle.offset": (0.0, 1e3),
    "payload.mass": (1e-4, 1e8), "payload.inertia": (1e-4, 1e10),
    "shuttle.mass": (1.0, 1e9), "shuttle.inertia": (1.0, 1e11),
    "joints.locked_stiffness": (1.0, 1e12), "joints.unlocked_stiffness": (1e-6, 1.0),
    "joints.gear_inertia": (0.0, 1e6),
}


class NumericalError(RuntimeError):
    """A computation that could not give an answer (overflow, no convergence, time
    bound); the message names the parameters to blame where there are any."""


def excerpt_number(v) -> str:
    """A short text of a number (never more than about 20 characters)."""
    try:
        return f"{float(v):.6g}"
    except (OverflowError, TypeError, ValueError):
        return "<not a float>"


def excerpt_text(e: Exception, limit: int = 120) -> str:
    """First line of an exception's text, at most ``limit`` characters."""
    text = " ".join(str(e).split())
    return text if len(text) <= limit else text[:limit] + "..."


def domain_warnings(arm: ArmModel) -> list[str]:
    """One warning per parameter outside :data:`DOMAIN` (empty inside)."""
    out = []
    for name, (lo, hi) in DOMAIN.items():
        v = arm.values[name]
        vals = v if isinstance(v, tuple) else (v,)
        for i, x in enumerate(vals):
            if not lo <= x <= hi:
                label = f"{name}[{i}]" if isinstance(v, tuple) else name
                out.append(f"{label} = {excerpt_number(x)} is outside the certified domain "
                           f"[{lo:g}, {hi:g}]: results are not certified")
    return out


def blame(arm: ArmModel) -> str:
    """' (parameters outside the certified domain: a, b)' or ''."""
    names = sorted({w.split(" = ")[0] for w in domain_warnings(arm)})
    return f" (parameters outside the certified domain: {', '.join(names)})" if names else ""


def build_model(arm: ArmModel, key=None) -> FullModel:
    """FullModel(arm, key); overflow in its constant matrices raises NumericalError."""
    try:
        with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
            fm = FullModel(arm, key)
    except (ArithmeticError, FloatingPointError) as e:
        raise NumericalError(f"the model's constant matrices overflowed ({e}){blame(arm)}") from None
    return fm


@dataclass
class Certificate:
    """What the checks of one computation found.

    Attributes
    ----------
    failures : list of str
        One message per failed check (root not at a count jump, unreliable count).
    non_monotone : int
        Counts found decreasing with omega during the bisection.
    variant : dict
        Root index -> coordinate variant whose count certified it (None: default).
    """

    failures: list = field(default_factory=list)
    non_monotone: int = 0
    variant: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failures and not self.non_monotone

    def messages(self) -> list[str]:
        out = list(self.failures)
        if self.non_monotone:
            out.append(f"the mode count decreased with frequency at {self.non_monotone} bisection point(s): "
                       "results are not certified")
        return out


def _variants():
    """The coordinate variants in the order they are tried: all absolute and all
    relative with diagonal scaling, the default's fixed scaling, then every mixed choice."""
    mixed = [v for v in itertools.product((False, True), repeat=5) if v not in (ABSOLUTE, RELATIVE)]
    return [ABSOLUTE, RELATIVE, None] + mixed


VARIANTS = _variants()


class Counter:
    """Wittrick-Williams count with checked signs (duck-types :meth:`FullModel.count`).

    ``primary`` (the all-absolute variant with diagonal scaling) is the solver's own
    model: the bisection counts on it first and the roots are refined on it.

    Parameters
    ----------
    arm : ArmModel
    fm : FullModel, optional
        The default variant, if already built.
    time_limit : float
        Seconds after which any further count raises :class:`NumericalError`.
    """

    def __init__(self, arm: ArmModel, fm: FullModel | None = None, time_limit: float = TIME_LIMIT):
        self.arm = arm
        self.fm = fm or build_model(arm)
        self.free = self.fm.free
        self._models = {None: self.fm}
        self.time_limit = float(time_limit)
        self._deadline = time.monotonic() + self.time_limit
        self.cert = Certificate()
        self.primary = VARIANTS[0]

    @contextlib.contextmanager
    def linalg_errors(self):
        """Turn a LAPACK failure (e.g. on a matrix with non-finite entries) into
        :class:`NumericalError` naming the parameters outside the domain."""
        try:
            yield
        except np.linalg.LinAlgError as e:
            raise NumericalError(f"linear algebra failed ({excerpt_text(e)}){blame(self.arm)}") from None

    def model(self, key) -> FullModel:
        """The FullModel of coordinate variant ``key`` (built on first use)."""
        if key not in self._models:
            self._models[key] = build_model(self.arm, key)
        return self._models[key]

    def _tick(self):
        if time.monotonic() > self._deadline:
            raise NumericalError(f"no answer within the time limit of {self.time_limit:g} s"
                                 f"{blame(self.arm)}")

    def inertia(self, key, omega: float) -> tuple[int, float]:
        """(negative eigenvalues, margin) of variant ``key`` at omega; margin >= 1 means
        every sign is beyond the rounding bound."""
        fm = self.model(key)
        A, H = fm.matrix_and_bound(omega)
        if not np.all(np.isfinite(A)):
            raise NumericalError(f"the dynamic stiffness overflowed at omega = {omega:.6g} rad/s"
                                 f"{blame(self.arm)}")
        lam, X = np.linalg.eigh(A)
        ax = np.abs(X)
        err = MARGIN * EPS * (np.einsum("ji,jk,ki->i", ax, H, ax) + np.max(np.abs(lam)))
        with np.errstate(divide="ignore", invalid="ignore"):
            margin = float(np.min(np.abs(lam) / err))
        return int(np.count_nonzero(lam < 0.0)), margin if math.isfinite(margin) else 0.0

    def j0_reliable(self, omega: float) -> bool:
        """No member within rounding of a clamped-clamped frequency (where J0 steps)."""
        for L, m, EI in self.fm._links:
            nu = float(nu_of(omega, L, m, EI))
            if nu >= 4.0:
                f = 1.0 / np.cosh(nu) - np.cos(nu) if nu < 700 else -np.cos(nu)
                if abs(f) <= 1e3 * EPS * nu:
                    return False
        return True

    def count_ex(self, omega: float, keys=None) -> tuple[int, int, bool, object]:
        """(J, J0, reliable, variant): the first variant whose signs are all certain,
        else the one with the largest margin (reliable False)."""
        self._tick()
        j0 = self.fm.clamped_count(omega)
        j0_ok = self.j0_reliable(omega)
        best = None
        for key in (keys or VARIANTS):
            s, margin = self.inertia(key, omega)
            if margin >= 1.0:
                return j0 + s, j0, j0_ok, key
            if best is None or margin > best[1]:
                best = (s, margin, key)
            self._tick()
        return j0 + best[0], j0, False, best[2]

    def count(self, omega: float) -> tuple[int, int]:
        """(J, J0) as :meth:`FullModel.count`, from the first of the default, absolute and
        relative variants whose signs are certain (the bisection's count)."""
        J, J0, _, _ = self.count_ex(omega, VARIANTS[:3])
        return J, J0

    def note_non_monotone(self):
        self.cert.non_monotone += 1

    def check_root(self, omega: float, index: int) -> tuple[bool, object, str]:
        """(certified, variant, reason): J(omega (1 - DELTA)) <= index < J(omega (1 + DELTA)),
        both counts reliable."""
        if not (math.isfinite(omega) and omega > 0.0):
            return False, None, f"frequency {index} is not a positive finite number"
        lo = self.count_ex(omega * (1.0 - DELTA))
        hi = self.count_ex(omega * (1.0 + DELTA))
        if not (lo[2] and hi[2]):
            return False, hi[3], (f"the mode count near omega = {omega:.6g} rad/s is not reliable "
                                  "(ill-conditioned)")
        if not lo[0] <= index < hi[0]:
            return False, hi[3], (f"omega = {omega:.6g} rad/s is not within {DELTA:g} of the step of the "
                                  f"mode count to {index + 1} (counts {lo[0]}, {hi[0]})")
        return True, hi[3] if hi[3] == lo[3] else lo[3], ""

    def null_vector(self, omega: float, good: float = 1e-12) -> tuple[np.ndarray, float]:
        """(q, error): the mode at a natural frequency omega on the documented coordinates
        q (unnormalised), from the coordinate variant with the smallest estimated error
        of the null vector (rounding bound over the gap to the next eigenvalue); the
        search stops at the first variant below ``good``."""
        best = None
        for key in VARIANTS:
            fm = self.model(key)
            A, H = fm.matrix_and_bound(omega)
            lam, X = np.linalg.eigh(A)
            i = int(np.argmin(np.abs(lam)))
            x = X[:, i]
            gap = np.min(np.abs(np.delete(lam, i))) if len(lam) > 1 else 1.0
            ax = np.abs(x)
            err = MARGIN * EPS * (ax @ H @ ax + np.max(np.abs(lam))) / gap
            if best is None or err < best[1]:
                best = (fm.unscale(x, omega), float(err))
            if err < good:
                break
            self._tick()
        return best

    def root_error(self, key, omega: float, index: int, h: float = 1e-6) -> float:
        """Estimated relative error of a root at omega refined on variant ``key``: the
        rounding bound of its crossing eigenvalue (number ``index`` in ascending order)
        over the eigenvalue's slope d lambda / d ln omega."""
        fm = self.model(key)
        A, H = fm.matrix_and_bound(omega)
        lam, X = np.linalg.eigh(A)
        x = np.abs(X[:, index])
        err = MARGIN * EPS * (x @ H @ x + np.max(np.abs(lam)))
        lp = np.linalg.eigvalsh(fm.matrix(omega * (1 + h)))[index]
        lm = np.linalg.eigvalsh(fm.matrix(omega * (1 - h)))[index]
        slope = abs(lp - lm) / (2 * h)
        return float(err / slope) if slope > 0 else math.inf
