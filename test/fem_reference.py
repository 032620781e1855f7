"""Independent finite-element reference model of the planar SRMS ("full" model).

Written from the physics of ``msg_docs/model.md`` only (no ``srms_core``
internals besides the parameter container :class:`srms_core.model.arm.ArmModel`),
to cross-check the exact dynamic-stiffness solver.

Model
-----
* Links 1 and 2: ``n`` Hermite-cubic Euler-Bernoulli elements each (consistent
  mass).  Nodal DOFs ``(v, v')``: transverse displacement along the link normal
  ``n_i`` (absolute, inertial frame) and its slope.  The link is inextensible:
  one rigid axial translation ``s_i`` with inertia ``m_b L`` (axial and bending
  motions of a straight beam are decoupled).
* Shuttle (free base): rigid body, DOFs ``X, Y, phi_S`` of its centre of mass,
  mass ``Ms`` and inertia ``Is``; ``u(O1) = (X, Y - dy phi_S)``.  Fixed base:
  ``u(O1) = 0``, ``phi_S = 0``.
* Payload: rigid body at ``O3`` with rotation ``phi_P``; its centre
  ``u(G) = u(O3) + phi_P (L3 + a) n3``; mass ``Mp``, inertia ``Ip`` about G.
* Joints: translations continuous at O1, O2, O3; relative rotations
  ``r1 = v1'(0) - phi_S``, ``r2 = v2'(0) - v1'(L1)``, ``r3 = phi_P - v2'(L2)``
  carry the spring ``joint_stiffness[j]`` and the gear inertia
  ``joint_inertia[j]`` (energies ``1/2 k r^2`` and ``1/2 Ig rdot^2``).

The constraints are imposed by a transformation ``u_all = T q`` from the
independent coordinates ``q`` to the vector of all physical coordinates
(including the three relative joint rotations as extra "coordinates" that carry
the joint spring and gear inertia), then ``K_r = T^T K T``, ``M_r = T^T M T``.

Accuracy
--------
Frequencies of cubic Hermite elements converge from above (nested meshes,
Rayleigh-Ritz) as ``c4 h^4 + c6 h^6 + ...``.  :func:`fem_flexible_extrapolated`
performs Richardson extrapolation over the meshes ``n, 2n, 4n``, eliminating
the ``h^4`` and ``h^6`` terms.  Measured with the defaults (12, 24, 48 elements
per link): the first ten flexible frequencies agree with a (16, 32, 64)
extrapolation to <= 2e-9 relative in every configuration tried (fixed/free
base, locked/unlocked joints); single meshes change by 3.4e-3 .. 8.8e-3
(8 -> 16 elements), 2.2e-4 .. 6.1e-4 (16 -> 32) and 1.4e-5 .. 3.9e-5 (32 -> 64)
(observed order 4.0).  Eigenvalues are computed in shift-inverted form (see
:func:`generalized_frequencies`), which keeps the roundoff floor near 1e-9
even for the 0.1 rad/s modes on the finest mesh.  ``python test/fem_reference.py``
prints this convergence study.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = [
    "beam_element", "beam_matrices", "generalized_frequencies", "Assembly", "assemble", "fem_frequencies",
    "split_near_zero", "expected_near_zero", "fem_flexible", "fem_flexible_extrapolated",
    "NEAR_ZERO_THRESHOLD",
]

#: Frequencies below this [rad/s] are near-zero (mechanism / rigid-body) modes.
NEAR_ZERO_THRESHOLD = 1e-2


# --------------------------------------------------------------------------
# Beam elements
# --------------------------------------------------------------------------
def beam_element(EI: float, m: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of a Hermite-cubic Euler-Bernoulli element.

    DOF order ``[v_a, v'_a, v_b, v'_b]``; length ``h``, mass per length ``m``.
    """
    k = EI / h**3 * np.array([
        [12.0, 6 * h, -12.0, 6 * h],
        [6 * h, 4 * h * h, -6 * h, 2 * h * h],
        [-12.0, -6 * h, 12.0, -6 * h],
        [6 * h, 2 * h * h, -6 * h, 4 * h * h],
    ])
    mm = m * h / 420.0 * np.array([
        [156.0, 22 * h, 54.0, -13 * h],
        [22 * h, 4 * h * h, 13 * h, -3 * h * h],
        [54.0, 13 * h, 156.0, -22 * h],
        [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
    ])
    return k, mm


def beam_matrices(EI: float, m: float, L: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Assembled bending K, M of a uniform beam of ``n`` equal elements.

    DOF order ``[v_0, v'_0, v_1, v'_1, ..., v_n, v'_n]`` (size ``2n + 2``).
    """
    nd = 2 * (n + 1)
    K = np.zeros((nd, nd))
    M = np.zeros((nd, nd))
    ke, me = beam_element(EI, m, L / n)
    for e in range(n):
        sl = slice(2 * e, 2 * e + 4)
        K[sl, sl] += ke
        M[sl, sl] += me
    return K, M


# --------------------------------------------------------------------------
# Full model assembly
# --------------------------------------------------------------------------
class Assembly:
    """Reduced matrices of the full model and the bookkeeping behind them.

    Independent coordinates ``q`` (relative, "tree" coordinates; fixed base
    7 + 4(n - 1), free base 10 + 4(n - 1)):

    ``[X, Y, phi_S,]`` (free base only) ``r1``, link 1 elastic ``(w_k, tau_k)``
    for nodes ``k = 1..n``, ``r2``, link 2 elastic ``(w_k, tau_k)``, ``r3``;

    where ``r_j`` are the joint relative rotations and ``w_k = v_k - v_0 - x_k v'_0``,
    ``tau_k = v'_k - v'_0`` the deflection and slope of a link relative to the
    tangent at its root.  Every physical coordinate is a linear form in ``q``
    (rows of ``T``); absolute slopes follow the chain
    ``v1'(0) = phi_S + r1``, ``v2'(0) = v1'(L1) + r2``, ``phi_P = v2'(L2) + r3``.

    The mass matrix is ``M = T^T M_all T``.  The stiffness of a beam is
    invariant under its rigid motions (``K_b R = 0`` exactly for Hermite
    cubics, which contain the linear fields), so ``T^T K_all T`` equals the
    root-clamped beam stiffness on ``(w, tau)`` plus ``lambda_j`` on ``r_j``;
    ``K`` is assembled in that form, which avoids the roundoff of cancelling
    large rigid-motion terms (``naive_stiffness()`` gives the literal
    ``T^T K_all T`` for comparison).

    Attributes
    ----------
    K, M : (nq, nq) reduced stiffness and mass.
    T : (na, nq) transformation ``u_all = T q`` to the physical coordinates.
    K_all, M_all : (na, na) matrices of the physical coordinates.
    q_names : names of the independent coordinates.
    rows : dict name -> row of ``T``: ``'X', 'Y', 'phi_S'``, ``'link1.s'``,
        ``'link1.v3'`` / ``'link1.t3'`` (absolute nodal displacement / slope),
        ``'payload.Gx', 'payload.Gy', 'payload.phi'``, ``'r1'..'r3'``.
    """

    def __init__(self, arm, n_elements: int = 16):
        n = int(n_elements)
        if n < 1:
            raise ValueError("n_elements must be >= 1")
        self.arm = arm
        self.n = n
        free = arm.base == "free"
        alpha = np.cumsum(np.asarray(arm.theta, dtype=float))
        e = [np.array([np.cos(a), np.sin(a)]) for a in alpha]
        nrm = [np.array([-np.sin(a), np.cos(a)]) for a in alpha]
        self.e, self.nrm = e, nrm
        link_data = ((arm.L1, arm.m1, arm.EI1), (arm.L2, arm.m2, arm.EI2))

        # ---- independent coordinates q ----
        q_names: list[str] = []
        if free:
            q_names += ["X", "Y", "phi_S"]
        for link in (1, 2):
            q_names.append(f"r{link}")
            for k in range(1, n + 1):
                q_names += [f"link{link}.w{k}", f"link{link}.tau{k}"]
        q_names.append("r3")
        nq = len(q_names)
        qi = {nm: i for i, nm in enumerate(q_names)}
        self.q_names, self.q_index = q_names, qi

        def unit(name):
            r = np.zeros(nq)
            r[qi[name]] = 1.0
            return r

        zero = np.zeros(nq)

        # ---- physical coordinates: rows of T as linear forms in q ----
        rows: list[np.ndarray] = []
        names: list[str] = []

        def add(name, row):
            names.append(name)
            rows.append(row)
            return len(rows) - 1

        if free:
            X, Y, phiS = unit("X"), unit("Y"), unit("phi_S")
            add("X", X)
            add("Y", Y)
            add("phi_S", phiS)
            u_root = (X, Y - arm.dy * phiS)      # u(O1)
        else:
            phiS = zero
            u_root = (zero, zero)
        rot_prev = phiS                           # absolute rotation left of the joint
        for i, (L, m, EI) in enumerate(link_data):
            link = i + 1
            ei, ni = e[i], nrm[i]
            s = ei[0] * u_root[0] + ei[1] * u_root[1]
            v0 = ni[0] * u_root[0] + ni[1] * u_root[1]
            t0 = rot_prev + unit(f"r{link}")
            add(f"link{link}.s", s)
            for k in range(n + 1):
                if k == 0:
                    vk, tk = v0, t0
                else:
                    vk = v0 + (L * k / n) * t0 + unit(f"link{link}.w{k}")
                    tk = t0 + unit(f"link{link}.tau{k}")
                add(f"link{link}.v{k}", vk)
                add(f"link{link}.t{k}", tk)
            u_root = (s * ei[0] + vk * ni[0], s * ei[1] + vk * ni[1])   # u at the tip
            rot_prev = tk                                                # v_i'(L_i)
        phiP = rot_prev + unit("r3")
        dG = arm.L3 + arm.a
        n3 = nrm[2]
        add("payload.Gx", u_root[0] + dG * n3[0] * phiP)
        add("payload.Gy", u_root[1] + dG * n3[1] * phiP)
        add("payload.phi", phiP)
        for j in range(3):
            add(f"r{j + 1}", unit(f"r{j + 1}"))

        T = np.vstack(rows)
        na = T.shape[0]
        ri = {nm: i for i, nm in enumerate(names)}
        K_all = np.zeros((na, na))
        M_all = np.zeros((na, na))
        if free:
            for nm, val in (("X", arm.Ms), ("Y", arm.Ms), ("phi_S", arm.Is)):
                M_all[ri[nm], ri[nm]] = val
        beams = []
        for i, (L, m, EI) in enumerate(link_data):
            link = i + 1
            M_all[ri[f"link{link}.s"], ri[f"link{link}.s"]] = m * L
            idx = np.array([ri[f"link{link}.{c}{k}"] for k in range(n + 1) for c in "vt"])
            Kb, Mb = beam_matrices(EI, m, L, n)
            K_all[np.ix_(idx, idx)] += Kb
            M_all[np.ix_(idx, idx)] += Mb
            beams.append(Kb)
        for nm, val in (("payload.Gx", arm.Mp), ("payload.Gy", arm.Mp), ("payload.phi", arm.Ip)):
            M_all[ri[nm], ri[nm]] = val
        kj = np.asarray(arm.joint_stiffness, dtype=float)
        ig = np.asarray(arm.joint_inertia, dtype=float)
        for j in range(3):
            K_all[ri[f"r{j + 1}"], ri[f"r{j + 1}"]] = kj[j]
            M_all[ri[f"r{j + 1}"], ri[f"r{j + 1}"]] = ig[j]

        # Stiffness in q: root-clamped beams on (w, tau), springs on r_j.
        K = np.zeros((nq, nq))
        for i, Kb in enumerate(beams):
            link = i + 1
            qidx = np.array([qi[f"link{link}.{c}{k}"] for k in range(1, n + 1) for c in ("w", "tau")])
            K[np.ix_(qidx, qidx)] += Kb[2:, 2:]
        for j in range(3):
            K[qi[f"r{j + 1}"], qi[f"r{j + 1}"]] += kj[j]

        self.T, self.K_all, self.M_all, self.rows = T, K_all, M_all, ri
        M = T.T @ M_all @ T
        self.K = K
        self.M = 0.5 * (M + M.T)

    # -- helpers -------------------------------------------------------------
    def naive_stiffness(self) -> np.ndarray:
        """The literal ``T^T K_all T`` (equal to ``K`` up to roundoff)."""
        K = self.T.T @ self.K_all @ self.T
        return 0.5 * (K + K.T)

    def rigid_motion(self, ux: float, uy: float, rot: float) -> np.ndarray:
        """Independent coordinates of the rigid motion ``u(P) = (ux, uy) + rot z x P``
        of the whole system (free base; P measured from O1)."""
        if self.arm.base != "free":
            raise ValueError("rigid motions exist only for the free base")
        q = np.zeros(len(self.q_names))
        qi = self.q_index
        q[qi["X"]] = ux                       # CM_S = (dy, 0): u = (ux - rot*0, uy + rot*dy)
        q[qi["Y"]] = uy + rot * self.arm.dy
        q[qi["phi_S"]] = rot
        return q


def assemble(arm, n_elements: int = 16) -> Assembly:
    """Build the reduced K, M of the full model (see :class:`Assembly`)."""
    return Assembly(arm, n_elements)


def generalized_frequencies(K: np.ndarray, M: np.ndarray, shift: float = 1.0) -> np.ndarray:
    """Square roots of the eigenvalues of ``K x = lambda M x`` (ascending).

    Solved in shift-inverted form ``M x = mu (K + shift M) x``,
    ``lambda = 1/mu - shift`` after a symmetric diagonal scaling (eigenvalues
    unchanged) that equilibrates the very different magnitudes of the
    coordinates.  The absolute error of a symmetric eigensolver is about
    ``eps`` times the largest eigenvalue: solved directly that is
    ``eps * omega_max^2`` (``omega_max`` grows like ``n^2``), which wipes out
    the 0.1 rad/s modes on fine meshes; inverted it is ``eps / shift``, i.e. a
    relative error ``~ eps (lambda + shift)^2 / (shift lambda)`` -- tiny from the
    near-zero modes to the tenth flexible one for ``shift ~ 1 (rad/s)^2``.
    Roundoff-negative eigenvalues (rigid-body modes) are clipped to 0.
    """
    d = 1.0 / np.sqrt(np.diag(M))
    Ks = K * d[:, None] * d[None, :]
    Ms = M * d[:, None] * d[None, :]
    mu = scipy.linalg.eigh(Ms, Ks + shift * Ms, eigvals_only=True)
    mu = mu[::-1]
    with np.errstate(divide="ignore"):
        lam = np.where(mu > 0, 1.0 / mu - shift, np.inf)
    return np.sqrt(np.clip(lam, 0.0, None))


def fem_frequencies(arm, n_elements: int = 16) -> np.ndarray:
    """All natural frequencies [rad/s] of the FEM, ascending (roundoff-negative
    eigenvalues of the rigid-body modes are clipped to 0)."""
    a = Assembly(arm, n_elements)
    return np.sort(generalized_frequencies(a.K, a.M))


def split_near_zero(omega, threshold: float = NEAR_ZERO_THRESHOLD):
    """Split ascending frequencies into ``(near_zero, flexible)`` at ``threshold`` [rad/s]."""
    omega = np.sort(np.asarray(omega, dtype=float))
    k = int(np.searchsorted(omega, threshold))
    return omega[:k], omega[k:]


def expected_near_zero(arm) -> int:
    """Number of near-zero modes: one per unlocked joint, three for a free base."""
    return int(sum(not b for b in arm.locked)) + (3 if arm.base == "free" else 0)


def fem_flexible(arm, n_modes: int = 10, n_elements: int = 16,
                 threshold: float = NEAR_ZERO_THRESHOLD):
    """``(near_zero, flexible[:n_modes])`` of one mesh."""
    nz, flex = split_near_zero(fem_frequencies(arm, n_elements), threshold)
    if len(flex) < n_modes:
        raise ValueError(f"mesh n={n_elements} has only {len(flex)} flexible modes; refine it")
    return nz, flex[:n_modes]


def fem_flexible_extrapolated(arm, n_modes: int = 10, n_elements: int = 12,
                              levels: int = 3, threshold: float = NEAR_ZERO_THRESHOLD,
                              return_error: bool = False):
    """First ``n_modes`` flexible frequencies, Richardson-extrapolated.

    Meshes ``n, 2n, ..., 2^(levels-1) n`` elements per link; the error expansion
    ``c4 h^4 + c6 h^6 + ...`` is eliminated term by term (``levels=2``: ``h^4``;
    ``levels=3``: ``h^4`` and ``h^6``).  With ``return_error`` also returns an
    error estimate: the absolute difference between the extrapolations of the
    last two orders (a conservative bound for the lower-order one).
    """
    if levels < 1:
        raise ValueError("levels must be >= 1")
    cols = [fem_flexible(arm, n_modes, n_elements * 2**i, threshold)[1] for i in range(levels)]
    table = [cols]
    p = 4
    while len(table[-1]) > 1:
        prev = table[-1]
        f = 2.0**p
        table.append([(f * prev[i + 1] - prev[i]) / (f - 1.0) for i in range(len(prev) - 1)])
        p += 2
    best = table[-1][-1]
    if not return_error:
        return best
    if levels == 1:
        return best, np.full_like(best, np.nan)
    err = np.abs(table[-1][-1] - table[-2][-1])
    return best, err


def _convergence_report(arm, n_modes=10, meshes=(4, 8, 16, 32, 64)):  # pragma: no cover
    import time
    print(f"configuration {arm.joints_label} {arm.base} theta={arm.theta_deg}")
    res = {}
    for n in meshes:
        nz, res[n] = fem_flexible(arm, n_modes, n)
        print(f"  n={n:3d}  near-zero={np.array2string(nz, precision=3)}  omega[:3]={res[n][:3]}")
    for a, b, c in zip(meshes, meshes[1:], meshes[2:]):
        order = np.log2(np.abs(res[a] - res[b]) / np.abs(res[b] - res[c]))
        print(f"  rel change n={b}->{c}: max {np.abs(res[c] / res[b] - 1).max():.2e}; "
              f"observed order (median) {np.median(order):.2f}")
    ref = fem_flexible_extrapolated(arm, n_modes, 16, 3)
    for n0 in (4, 6, 8, 12):
        t0 = time.perf_counter()
        ex, est = fem_flexible_extrapolated(arm, n_modes, n0, 3, return_error=True)
        dt = time.perf_counter() - t0
        r2 = fem_flexible_extrapolated(arm, n_modes, n0, 2)
        print(f"  from n={n0:2d}: max rel diff vs 3-level(16,32,64): 2-level {np.max(np.abs(r2 / ref - 1)):.1e}, "
              f"3-level {np.max(np.abs(ex / ref - 1)):.1e} (estimate {np.max(est / ex):.1e}) [{dt:.3f} s]")


if __name__ == "__main__":  # pragma: no cover
    from srms_core import default_model
    base = default_model()
    for cfg in [((1, 1, 1), "fixed", (90, 0, 0)), ((1, 0, 1), "free", (90, 30, 0)),
                ((0, 1, 1), "fixed", (60, 45, -30)), ((1, 1, 0), "free", (120, -60, 90)),
                ((0, 0, 0), "fixed", (90, 0, 0)), ((0, 0, 0), "free", (45, 90, -45)),
                ((1, 1, 1), "free", (0, 180, 0))]:
        locked, b, th = cfg
        _convergence_report(base.with_configuration(tuple(bool(x) for x in locked), b, th))
