"""The paper's coefficient determinant (Eqs. 1-25), assembled row by row
(the paper model's roots and mode shapes are in :mod:`srms_core.exact.paper_model`).

Wiedemann et al., J. Sound Vib. 307 (2007) 265-279, Section 2.  Each flexible
link i = 1, 2 has the general solution of EI_i W'''' = m_bi omega^2 W (Eq. 1)
with k_i^2 = omega sqrt(m_bi / EI_i) (Eq. 2); the eight boundary conditions at
O1, O2 (both sides) and O3 give the 8x8 system of Eq. 3, whose determinant
vanishes at the natural frequencies (Eq. 4).  The elements d_ij of Eq. 21 are
NOT transcribed (the printed ones contain typos, see the module notes below):
every row is built from the boundary condition it represents, as a linear
combination of "W rows" -- the value and derivatives 0..3 of W_i at a point as
row vectors in the coefficients (:func:`w_rows`).

Simplifications of the paper, kept on purpose (this is the *paper* model):

- integral terms of Eqs. 13-14 neglected (the ``(Mp + M2) W1(L1)`` term of
  Eq. 14 is kept, M2 = m_b2 L2);
- link 2's deflection W2 is measured in the tangent frame at O2 and solves the
  homogeneous beam equation (the inertia of link 2 due to the motion of that
  frame is the neglected integral);
- Shuttle of Eqs. 8-9: O1 moves only along the normal n1 of link 1 (W1(0)), the
  Shuttle rotates by W1'(0) - Delta_theta1;
- payload accelerations: only the components written in Eqs. 10, 12, 17
  (exact for theta3 = 0);
- gear inertias on the slopes W1'(0) and W2'(0) (Eqs. 22, 24); none at joint 3.

Basis (equivalent to Eq. 1, chosen per link and per frequency; the zeros of
the determinant do not depend on the basis): the scaled basis of the full model,
:func:`srms_core.exact.beam.basis` in xi = x / L with nu = k L (derivatives in x are its
xi-derivatives over L^d):

- nu < ``beam.NU_SWITCH``: scaled Krylov-Duncan functions
  ``psi_j(x) = F_j(k x) / nu^j`` with ``F_0 = (cosh + cos)/2``,
  ``F_1 = (sinh + sin)/2``, ``F_2 = (cosh - cos)/2``, ``F_3 = (sinh - sin)/2``
  summed as power series of positive terms (no cancellation), which tend to
  ``1, x/L, (x/L)^2/2, (x/L)^3/6`` as k -> 0 (so the near-zero modes are resolved);
- nu >= ``beam.NU_SWITCH``: ``cos kx, sin kx, exp(-kx), exp(-k(L - x))`` (the
  hyperbolic pair as exponentials decaying from each end: no overflow).

:func:`paper_coefficients` converts back to the paper's A_i, B_i, C_i, D_i.

Sign conventions (derived from the virtual work of the beam,
``delta(1/2 int EI W''^2) = ... + [EI W'' dW' - EI W''' dW]_0^L``: the end
loads conjugate to W(0), W'(0), W(L), W'(L) are EI W'''(0), -EI W''(0),
-EI W'''(L), EI W''(L); inertia forces of the attached bodies are
+omega^2 times d(kinetic energy)/d(coordinate) for harmonic motion):

- Eq. 5: Delta_theta1 = EI1 W1''(0) / lambda1 (spring moment = root moment);
  the Shuttle rotates by W1'(0) - Delta_theta1.
- Eq. 8: EI1 W1''(0) = -omega^2 [Is phi_S + Dy Ms (W1(0) cos th1 + Dy phi_S)],
  minus sign as printed (the root moment is conjugate to -W'(0)).
- Eq. 9: printed "EI1 W1''(0)" is a typo for the shear EI1 W1'''(0) (the printed
  d21..d24 carry k1^3): EI1 W1'''(0) = +omega^2 Ms [W1(0) + Dy phi_S cos th1].
- Eqs. 13, 18: EI W''(L) = +omega^2 (...), Eqs. 14, 19: -EI W'''(L) = +omega^2
  (...), all as printed; Eq. 11: Delta_theta3 = +EI2 W2''(L2) / lambda3 (the
  end moment is conjugate to +W'(L), and the kinetic energy depends on W2'(L2)
  and Delta_theta3 only through their sum).
- Eq. 16: EI2 W2''(0) = lambda2 W2'(0); Eq. 22: -EI1 W1''(0) = Ig1 omega^2
  W1'(0); Eq. 24: -EI2 W2''(0) = Ig2 omega^2 W2'(0), as printed.  Both joint
  terms are used together, EI W''(0) = (lambda - Ig omega^2) W'(0), so the
  residual stiffness of an unlocked joint (1e-3 N m/rad) is kept and its
  mechanism mode appears as a near-zero root (Eqs. 22/24 are its lambda -> 0
  form; Eq. 16 is the locked form, Ig = 0 for a locked joint).
- Fixed base: W1(0) = 0 and EI1 W1''(0) = (lambda1 - Ig1 omega^2) W1'(0).
- Free base, joint 1 unlocked: Eq. 22 replaces Eq. 8 (as in the paper); in
  Eq. 9 the Shuttle rotation is taken from Eq. 8 with the joint moment
  lambda1 Delta_theta1 -> 0, i.e. phi_S = -Ms Dy cos th1 W1(0) / (Is + Ms Dy^2).
  (The printed row 2 with Delta_theta1 = EI1 W1''(0)/lambda1 and lambda1 =
  1e-3 would make phi_S ~ 1e9 W1'(0) unless cos th1 = 0; at th1 = 90 deg, the
  paper's Table 1 case, both coincide.)  This leaves the Shuttle-rotation
  mechanism at exactly omega = 0.
- Only cosines of the joint angles appear, so the sign of each angle is
  irrelevant in this model.

Row order (paper's equation numbers): 0: Eq. 8 (free) / joint-1 condition
(fixed), 1: Eq. 9 (free) / W1(0) = 0 (fixed), 2: Eq. 13, 3: Eq. 14,
4: Eq. 16/24, 5: Eq. 18, 6: Eq. 19, 7: Eq. 15.  Rows 0-6 carry the signs of
the paper's rows 1-7 of Eq. 21; Eq. 15 is kept as row 7 instead of
eliminating D2 = -B2.  Columns: link 1 basis functions 0..3, link 2 basis
functions 0..3.

Typos found in the printed Eq. 21 (the paper's 7x7 form, column "B2" =
cos - cosh), by comparing with the paper-basis matrix of this module
(``paper_matrix(..., basis='paper', scaled=False)``):
d42 (a stray "+ (Mp + M2) omega^2 Sh1" and a missing factor S1 on the
k1 Mp omega^2 cos th2 (...) term), d61 and d63 (a stray factor C1 on the
(a + L3) Mp cos(th2 + th3) term), d64 (C1 instead of Ch1 there), d66 (the
signs of the I_p and (a + L3)^2 M_p terms: both should be negative), d73
(C1 instead of Ch1); Eq. 9 (W1'' for W1'''), Eq. 25 (I_a2 for I_g2).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import linalg

from ..model import validation
from ..model.arm import ArmModel
from ..model.yaml_reader import excerpt
from . import beam

__all__ = ["paper_matrix", "paper_determinant", "paper_coefficients", "paper_null_vector", "w_rows",
           "link_nu", "ROW_EQUATIONS"]

#: Singular values below this fraction of the largest count towards the nullity of a mode.
NULLITY_RCOND = 1e-9

#: The boundary condition of each row of :func:`paper_matrix`, per base.
ROW_EQUATIONS = {
    "free": ("Eq. 8 (locked) / Eq. 22 (unlocked joint 1)", "Eq. 9", "Eq. 13", "Eq. 14",
             "Eq. 16 / Eq. 24", "Eq. 18", "Eq. 19", "Eq. 15"),
    "fixed": ("EI1 W1''(0) = (lambda1 - Ig1 omega^2) W1'(0) (Eq. 22 with spring)", "W1(0) = 0",
              "Eq. 13", "Eq. 14", "Eq. 16 / Eq. 24", "Eq. 18", "Eq. 19", "Eq. 15"),
}

# Coefficient vectors (A, B, C, D) of sin, cos, sinh, cosh for each basis function.
_KD_TO_PAPER = 0.5 * np.array([[0.0, 1.0, 0.0, -1.0],   # A  (columns: F0, F1, F2, F3)
                               [1.0, 0.0, -1.0, 0.0],   # B
                               [0.0, 1.0, 0.0, 1.0],    # C
                               [1.0, 0.0, 1.0, 0.0]])   # D
_SIGN_KD = float(np.sign(np.linalg.det(_KD_TO_PAPER)))     # times positive 1/nu^j
_SIGN_EXP = float(np.sign(np.linalg.det(np.array(          # e^{-beta} -> 1: same sign
    [[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 1.0], [0.0, 0.0, 1.0, 1.0]]))))


# ----------------------------------------------------------------------------
# basis functions of one link (vectorised over frequencies)
# ----------------------------------------------------------------------------
def link_nu(arm: ArmModel, omega, link: int):
    """nu_i = k_i L_i of Eq. 2 for link i (1 or 2), for an array of omega [rad/s]."""
    return beam.nu_of(omega, *((arm.L1, arm.m1, arm.EI1) if link == 1 else (arm.L2, arm.m2, arm.EI2)))


def _scaled_basis(nu: np.ndarray, L: float, x) -> np.ndarray:
    """(N, 4, 4): x-derivatives 0..3 (axis 1) of the 4 functions (axis 2) of
    :func:`srms_core.exact.beam.basis` at x (a scalar, or an array shaped like nu)."""
    return beam.basis_derivatives(nu, np.asarray(x, dtype=float) / L) / (L ** np.arange(4.0))[None, :, None]


def _paper_basis(k: np.ndarray, x) -> np.ndarray:
    """(N, 4, 4): derivatives 0..3 (axis 1) of sin, cos, sinh, cosh (Eq. 1, axis 2) at x."""
    k = np.asarray(k, dtype=float)
    n = np.arange(4.0)
    out = np.empty((k.shape[0], 4, 4))
    kn = k[:, None] ** n[None, :]                      # (N, 4): k^n
    s = k * x
    ph = s[:, None] + 0.5 * np.pi * n[None, :]
    out[:, :, 0] = kn * np.sin(ph)
    out[:, :, 1] = kn * np.cos(ph)
    out[:, :, 2] = kn * np.where(n % 2 == 0, np.sinh(s)[:, None], np.cosh(s)[:, None])
    out[:, :, 3] = kn * np.where(n % 2 == 0, np.cosh(s)[:, None], np.sinh(s)[:, None])
    return out


def _to_paper(nu: float) -> np.ndarray:
    """4x4 T with (A, B, C, D) = T @ basis coefficients, for one link at nu = k L."""
    if nu < beam.NU_SWITCH:
        return _KD_TO_PAPER / nu ** np.arange(4)[None, :]
    e = math.exp(-nu)
    return np.array([[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0],
                     [0.0, 0.0, -1.0, e], [0.0, 0.0, 1.0, e]])


def _w_rows(arm: ArmModel, omega: np.ndarray, link: int, x: float, kind: str = "scaled", ncol: int = 8):
    """(N, 4, ncol): row d is W_link^(d)(x) as a row vector in the coefficients
    (8 basis coefficients, then any extra unknowns)."""
    nu, L = link_nu(arm, omega, link), (arm.L1 if link == 1 else arm.L2)
    B = _scaled_basis(nu, L, x) if kind == "scaled" else _paper_basis(nu / L, x)
    R = np.zeros((omega.shape[0], 4, ncol))
    R[:, :, 4 * (link - 1):4 * link] = B
    return R


def w_rows(arm: ArmModel, omega: float, link: int, x: float, basis: str = "scaled") -> np.ndarray:
    """Value and derivatives 0..3 of W_link at x as row vectors in the 8 coefficients.

    Returns an array (4, 8): ``w_rows(...)[d] @ c`` is d^d W_link / dx^d at x for
    the coefficient vector c of :func:`paper_matrix` (``basis='scaled'``) or of
    the paper's (A1, B1, C1, D1, A2, B2, C2, D2) (``basis='paper'``).
    """
    validation.instance("arm", arm, ArmModel)
    w = validation.number("omega", omega, 0.0, low_open=True, unit="rad/s")
    validation.integer("link", link, 1, 2)
    validation.choice("basis", basis, ("scaled", "paper"))
    return _w_rows(arm, np.array([w]), link, float(x), basis)[0]


# ----------------------------------------------------------------------------
# the boundary-condition matrix (Eq. 3)
# ----------------------------------------------------------------------------
def _raw_matrix(arm: ArmModel, omega: np.ndarray, kind: str = "scaled", augmented: bool = False) -> np.ndarray:
    """Unscaled boundary-condition rows, each in its physical units.

    ``augmented=False``: the 8x8 of Eq. 3, (N, 8, 8), Delta_theta3 of Eq. 11
    substituted.  ``augmented=True``: (N, 9, 9), Delta_theta3 kept as a 9th
    unknown and Eq. 11 as a 9th row, lambda3 Delta_theta3 - EI2 W2''(L2) = 0.
    Eliminating it gives back the 8x8, so det9 = lambda3 det8 (same zeros, same
    sign); the 9x9 stays well conditioned for an unlocked joint 3 (lambda3 =
    1e-3 puts EI2 / lambda3 ~ 1e9 into the 8x8, whose scaled determinant then
    jumps across the joint-3 mechanism root within a relative 1e-8 in omega)."""
    N = omega.shape[0]
    w2 = (omega ** 2)[:, None]
    th1, th2, th3 = arm.theta
    c1, c2, c3, c23 = math.cos(th1), math.cos(th2), math.cos(th3), math.cos(th2 + th3)
    lam = arm.joint_stiffness
    Ig = arm.joint_inertia
    EI1, EI2, Mp, Ip = arm.EI1, arm.EI2, arm.Mp, arm.Ip
    d3 = arm.L3 + arm.a                      # O3 to G
    R = arm.L2 + d3 * c3                     # lever arm about O2 of Eqs. 12-13
    M2 = arm.m2 * arm.L2                     # mass of link 2 (Eq. 14)

    W1a = _w_rows(arm, omega, 1, 0.0, kind, 9)        # W1^(d)(0)
    W1b = _w_rows(arm, omega, 1, arm.L1, kind, 9)     # W1^(d)(L1)
    W2a = _w_rows(arm, omega, 2, 0.0, kind, 9)        # W2^(d)(0)
    W2b = _w_rows(arm, omega, 2, arm.L2, kind, 9)     # W2^(d)(L2)

    # kinematics of the end effector and payload
    dth3 = np.zeros((N, 9))                       # rotation at O3 relative to link 2 (unknown 9)
    dth3[:, 8] = 1.0
    psi3 = W2b[:, 1] + dth3                        # W2'(L2) + Delta_theta3
    phi = W1b[:, 1] + psi3                         # Eq. 10: payload rotation
    u1M = W1b[:, 0] * c2 + W2b[:, 0] + W1b[:, 1] * R + psi3 * d3 * c3     # Eq. 12: G normal to link 2
    u2M = W1b[:, 0] * c23 + psi3 * d3 + (W2b[:, 0] + W1b[:, 1] * R) * c3  # Eq. 17: G normal to end effector
    un1 = W1b[:, 0] + psi3 * d3 * c23 + (W2b[:, 0] + W1b[:, 1] * R) * c2  # Eq. 14: G normal to link 1

    A = np.empty((N, 9, 9))
    if arm.base == "free":
        J = arm.Is + arm.Ms * arm.dy ** 2
        if arm.locked[0]:
            dth1 = EI1 * W1a[:, 2] / lam[0]        # Eq. 5
            phiS = W1a[:, 1] - dth1                # Shuttle rotation
            # Eq. 8 as EI1 W1''(0) + omega^2 [Is phiS + Dy Ms (W1(0) cos th1 + Dy phiS)] = 0
            A[:, 0] = EI1 * W1a[:, 2] + w2 * (arm.Is * phiS + arm.dy * arm.Ms * (W1a[:, 0] * c1 + arm.dy * phiS))
        else:
            # Eq. 22 as EI1 W1''(0) + Ig1 omega^2 W1'(0) = 0; Shuttle rotation from
            # Eq. 8 with zero joint moment (see module notes)
            phiS = -(arm.Ms * arm.dy * c1 / J) * W1a[:, 0]
            A[:, 0] = EI1 * W1a[:, 2] + Ig[0] * w2 * W1a[:, 1]
        # Eq. 9 (shear, W1''' -- printed W1'' is a typo) as Ms omega^2 [...] - EI1 W1'''(0) = 0
        A[:, 1] = w2 * arm.Ms * (W1a[:, 0] + arm.dy * phiS * c1) - EI1 * W1a[:, 3]
    else:
        # fixed base: joint-1 spring and (unlocked) gear inertia on W1'(0); O1 held
        A[:, 0] = EI1 * W1a[:, 2] - (lam[0] - Ig[0] * w2) * W1a[:, 1]
        A[:, 1] = W1a[:, 0]
    # Eq. 13 as -EI1 W1''(L1) + omega^2 [Ip phi + Mp R u1M] = 0 (integral neglected)
    A[:, 2] = -EI1 * W1b[:, 2] + w2 * (Ip * phi + Mp * R * u1M)
    # Eq. 14 as EI1 W1'''(L1) + omega^2 [(Mp + M2) W1(L1) + Mp (...)] = 0 (integral neglected)
    A[:, 3] = EI1 * W1b[:, 3] + w2 * (M2 * W1b[:, 0] + Mp * un1)
    # Eq. 16 (locked) / Eq. 24 (unlocked) as (lambda2 - Ig2 omega^2) W2'(0) - EI2 W2''(0) = 0
    A[:, 4] = (lam[1] - Ig[1] * w2) * W2a[:, 1] - EI2 * W2a[:, 2]
    # Eq. 18 as -EI2 W2''(L2) + omega^2 [Ip phi + Mp (L3 + a) u2M] = 0
    A[:, 5] = -EI2 * W2b[:, 2] + w2 * (Ip * phi + Mp * d3 * u2M)
    # Eq. 19 as EI2 W2'''(L2) + omega^2 Mp u1M = 0
    A[:, 6] = EI2 * W2b[:, 3] + w2 * Mp * u1M
    # Eq. 15: W2(0) = 0
    A[:, 7] = W2a[:, 0]
    # Eq. 11 as lambda3 Delta_theta3 - EI2 W2''(L2) = 0
    A[:, 8] = lam[2] * dth3 - EI2 * W2b[:, 2]
    if augmented:
        return A
    # substitute Delta_theta3 = EI2 W2''(L2) / lambda3 (Eq. 11)
    return A[:, :8, :8] + A[:, :8, 8:9] * (EI2 * W2b[:, 2, :8] / lam[2])[:, None, :]


def _equilibrate(A: np.ndarray, sweeps: int = 2, return_columns: bool = False):
    """Alternately normalise rows and columns to unit 2-norm (positive factors:
    the sign of the determinant is unchanged).  With ``return_columns`` also the
    column factors c (scaled = diag(r) A diag(c); unknowns = c * scaled unknowns)."""
    col = np.ones(A.shape[:-2] + (1, A.shape[-1]))
    for _ in range(sweeps):
        A = A / np.linalg.norm(A, axis=-1, keepdims=True)
        cn = np.linalg.norm(A, axis=-2, keepdims=True)
        A = A / cn
        col = col / cn
    return (A, col[..., 0, :]) if return_columns else A


def _scaled(arm: ArmModel, omega: np.ndarray):
    """Equilibrated augmented matrices (N, 9, 9) and the sign factor that makes
    sign(det) equal to the sign of the paper-basis determinant of Eq. 4."""
    A = _equilibrate(_raw_matrix(arm, omega, augmented=True))
    s1 = np.where(link_nu(arm, omega, 1) < beam.NU_SWITCH, _SIGN_KD, _SIGN_EXP)
    s2 = np.where(link_nu(arm, omega, 2) < beam.NU_SWITCH, _SIGN_KD, _SIGN_EXP)
    return A, s1 * s2


def paper_matrix(arm: ArmModel, omega: float, basis: str = "scaled", scaled: bool = True) -> np.ndarray:
    """The 8x8 boundary-condition matrix of Eq. 3 at ``omega`` [rad/s].

    Rows: see :data:`ROW_EQUATIONS` (paper rows 1-7 of Eq. 21, then Eq. 15).
    Columns: the 4 basis functions of link 1, then of link 2 (``basis='scaled'``,
    see the module notes) or the paper's A1, B1, C1, D1, A2, B2, C2, D2
    (``basis='paper'``, sin/cos/sinh/cosh; overflows for large k L).
    ``scaled=True`` normalises each row, then each column, to unit 2-norm (this
    changes the determinant by a positive factor only).
    """
    validation.instance("arm", arm, ArmModel)
    w = validation.number("omega", omega, 0.0, low_open=True, unit="rad/s")
    validation.choice("basis", basis, ("scaled", "paper"))
    A = _raw_matrix(arm, np.array([w]), basis)[0]
    if scaled:
        A = _equilibrate(A, 1)
    return A


def paper_determinant(arm: ArmModel, omega):
    """Scaled determinant with the zeros and the sign of the paper's det[d_ij] (Eq. 4).

    Evaluated on the equilibrated 9x9 form (Delta_theta3 as an unknown, see
    :func:`_raw_matrix`), vectorised over ``omega``.  Returns (det, smin) arrays:
    the signed determinant and the smallest singular value of the scaled matrix.
    """
    validation.instance("arm", arm, ArmModel)
    om = validation.floats(omega)
    if om is None or not np.all(om > 0):
        raise ValueError(f"omega must be finite numbers > 0 [rad/s], got {excerpt(omega)}")
    om = np.atleast_1d(om)
    A, sg = _scaled(arm, om)
    det = sg * np.linalg.det(A)
    smin = np.linalg.svd(A, compute_uv=False)[:, -1]
    return det, smin




# ----------------------------------------------------------------------------
# coefficients and null vectors
# ----------------------------------------------------------------------------
def paper_coefficients(arm: ArmModel, omega: float, coefficients) -> np.ndarray:
    """Convert scaled-basis coefficients (8,) to the paper's (A1, B1, C1, D1, A2, B2, C2, D2)."""
    validation.instance("arm", arm, ArmModel)
    w = validation.number("omega", omega, 0.0, low_open=True, unit="rad/s")
    c = np.asarray(coefficients, dtype=float).reshape(8)
    out = np.empty(8)
    for i in range(2):
        out[4 * i:4 * i + 4] = _to_paper(float(link_nu(arm, w, i + 1))) @ c[4 * i:4 * i + 4]
    return out



def paper_null_vector(arm: ArmModel, omega: float) -> tuple[np.ndarray, np.ndarray, int]:
    """(z, s, nullity) of the equilibrated 9x9 matrix (:func:`_raw_matrix`, augmented) at
    ``omega`` [rad/s]: z (9,) the right singular vector of its smallest singular value,
    in the unknowns of the unscaled matrix (the 8 scaled-basis coefficients, then
    Delta_theta3 of Eq. 11), unnormalised; s (9,) its singular values, descending;
    nullity, the number of them below ``NULLITY_RCOND`` times the largest."""
    validation.instance("arm", arm, ArmModel)
    w = validation.number("omega", omega, 0.0, low_open=True, unit="rad/s")
    As, col = _equilibrate(_raw_matrix(arm, np.array([w]), augmented=True)[0], 2, return_columns=True)
    _, s, vh = np.linalg.svd(As)
    nullity = int(linalg.null_space(As, rcond=NULLITY_RCOND).shape[1])
    return vh[-1] * col, s, nullity
