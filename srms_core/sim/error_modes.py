"""The modes of the linearised reduced model (Eq. 28) that the simulator's step
control and high-mode damping use, and the error norm in those modes.

* :func:`linearised_modes`: at given joint angles, the resolved modes (their local
  error limits the step): those below the cut-off and, above it, those the run's
  inputs excite (``resolve``, chosen by :mod:`srms_core.sim.participation` from the
  inputs and their spectra, up to the basis's limit or a user's max_frequency cap);
  and the damping matrix of the others (``high_mode_damping``: their vibration, which
  the basis does not represent or the run does not excite, dies out; their
  quasi-static deflection is kept);
* :func:`error_ratio`: a step's local error against the tolerance in the modal
  energy norm (numpy form of the compiled :func:`srms_core.sim.fast_step.error_ratio`).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["pencil_modes", "linearised_modes", "error_ratio", "ERROR_MODES_MOVE", "AMPLITUDE_FLOOR",
           "RESOLVE_FRACTION", "RESOLVE_MAX_FACTOR", "HIGH_MODE_DAMPING", "RIGID_FREQUENCY"]

#: Joint motion [rad] after which the modes of the error norm (and the damping of the modes
#: above the cut-off) are computed anew: small enough that the modes of the error norm stay
#: those of the present angles, large enough that a slew recomputes them rarely
#: (docs/simulator-notes.md).
ERROR_MODES_MOVE = 0.005
#: Modes whose amplitude is below this fraction of the largest one do not limit the step.
AMPLITUDE_FLOOR = 1e-2
#: A mode above the cut-off whose amplitude is at least this fraction of the largest one is
#: the motion itself, not the quasi-static response to loads: it limits the step like the kept
#: modes (a joint-spring mode excited alone vibrates at its frequency; in slews and after
#: brakes the modes above the cut-off stay below it and are left to the dissipation)
RESOLVE_FRACTION = 0.5
#: ... but only up to this multiple of the cut-off: a state whose energy sits in the joint-spring
#: and constraint-shape modes of hundreds of Hz (undamped with high_mode_damping = 0) would
#: otherwise be integrated at microsecond steps (docs/simulator-notes.md); 10 x 30 rad/s keeps
#: 1-1-1's 66 and 241 rad/s modes
RESOLVE_MAX_FACTOR = 10.0
#: default damping ratio of the modes above the cut-off
HIGH_MODE_DAMPING = 0.01
#: Modes below this frequency [rad/s] count as rigid-body or mechanism modes in the error norm.
RIGID_FREQUENCY = 1e-3


def pencil_modes(K, M):
    """(omega (n,) [rad/s], Phi (n, n), Phi^T M (n, n)) of the pencil (K, M) (n, n)
    each, Phi M-orthonormal (columns); negative eigenvalues (rounding) clipped to
    omega = 0."""
    # LAPACK's dsygvd, the driver of scipy.linalg.eigh(K, M) called directly: the same
    # numbers at less cost (the step control recomputes these modes every ERROR_MODES_MOVE
    # of a slew; docs/simulator-notes.md)
    lam, Phi, info = scipy.linalg.lapack.dsygvd(K, M)
    if info != 0:
        raise np.linalg.LinAlgError(f"the linearised mass matrix is not positive definite (LAPACK dsygvd info {info})")
    return np.sqrt(np.clip(lam, 0.0, None)), Phi, Phi.T @ M


def linearised_modes(model, theta, servo, locked_stiffness, max_frequency: float, high_mode_damping: float,
                     resolve=None):
    """The modes of the step control at the joint angles ``theta``.

    Parameters
    ----------
    model : srms_core.reduced.tangent_model.ReducedModel
    theta : ndarray (3,) [rad]
        Joint angles of the linearisation (Eq. 28).
    servo : 3 bool
        Joints under a rate or position servo: held by their brake stiffness in the
        modes of the error norm (a stiff servo holds the joint: its fast pole is not
        a vibration to resolve), free in the equations (their slewing, a mechanism
        mode, is not damped).
    locked_stiffness : ndarray (3,) [N m/rad]
        ``joints.locked_stiffness`` of the arm.
    max_frequency : float [rad/s]
        The base cut-off (30 rad/s unless the user caps it): modes below it are always
        resolved; above it only those ``resolve`` selects.
    high_mode_damping : float [1]
        Damping ratio given to the modes above the cut-off (0: none).
    resolve : callable(omega (n,), Phi (nq, n), record=True) -> bool (n,), optional
        Modes above the cut-off to keep all the same (resolved, undamped): those the
        run's inputs excite (:mod:`srms_core.sim.participation`); called for the pencil
        of the error norm and, with a servo, for that of the equations.

    Returns
    -------
    omega : ndarray (nf + nh,) [rad/s]
        The kept flexible modes, then those above the cut-off.
    B : ndarray (nf + nr + nh, nq) [kg^0.5 m per unit of q]
        Their rows of Phi^T M (a change of q to the M-orthonormal modal coordinates),
        with the nr kept rigid/mechanism rows in between.
    (nf, nr) : (int, int)
    C_high : ndarray (nq, nq) or None
        Damping matrix of the modes above the cut-off (zero rows and columns of the
        Shuttle pose: internal), None if there is none.
    P_kept : ndarray (nq, nq)
        Projector onto the kept (flexible and rigid/mechanism) modes, Phi_kept B_kept:
        the interpolation of samples between steps takes the accelerations through it
        (those of the unresolved modes, of order omega^2 times their amplitude, would
        be multiplied by h^2).
    """
    m = model
    K0, M = m.linearise(theta)
    K = K0.copy()
    th = m.layout.theta
    for j in range(3):
        if servo[j]:
            K[th[j], th[j]] += locked_stiffness[j] - m.lam[j]
    w, Phi, B = pencil_modes(K, M)
    keep = w < max_frequency
    if resolve is not None:
        keep |= resolve(w, Phi)
    flex = keep & (w > RIGID_FREQUENCY)
    high = ~keep
    # modes above the cut-off: damped at the ratio high_mode_damping (their quasi-static
    # deflection is kept; their vibration, which the basis does not represent, is not)
    # (of the equations themselves: a servo-driven joint is free there, so that its
    # slewing, a mechanism mode, is not damped)
    wd, Phid, Bd = (w, Phi, B) if not any(servo) else pencil_modes(K0, M)
    hd = wd >= max_frequency
    if resolve is not None:
        hd &= ~(keep if wd is w else resolve(wd, Phid, False))
    C_high = None
    if high_mode_damping > 0.0 and np.any(hd):
        C_high = (Bd[hd].T * (2.0 * high_mode_damping * wd[hd])) @ Bd[hd]
        C_high = 0.5 * (C_high + C_high.T)
        C_high[:m.layout.nb, :] = 0.0
        C_high[:, :m.layout.nb] = 0.0
    # rows: kept flexible modes, kept rigid/mechanism modes, then the modes above the
    # cut-off (only their amplitude is used: it sets the floor of the tolerances)
    return (np.concatenate([w[flex], w[high]]), np.vstack([B[flex], B[keep & ~flex], B[high]]),
            (int(np.count_nonzero(flex)), int(np.count_nonzero(keep & ~flex))), C_high, Phi[:, keep] @ B[keep])


def error_ratio(w, B, nf, nr, q, q_ref, qd, e, atol, rtol, floor_frac, resolve_frac, resolve_max):
    """The local error ``e`` (nq,) against the tolerance in the modal energy norm
    (see srms_core.sim.stepping.Stepper.error_norm); numpy form of ``fast_step.error_ratio``.

    w (nf + nh,) [rad/s]: the kept flexible modes, then those above the cut-off;
    B (nf + nr + nh, nq): their rows of Phi^T M, the nr rigid/mechanism rows in
    between; q, q_ref, qd (nq,): the state and the rest coordinates; atol
    [kg^0.5 m/s], rtol [1]; floor_frac: AMPLITUDE_FLOOR; resolve_frac:
    RESOLVE_FRACTION; resolve_max [rad/s]: the highest mode it applies to.  Returns max over the
    modes of |error| / tolerance (1: at tolerance).
    """
    z, zd, ez = B @ (q - q_ref), B @ qd, B @ e
    amp_f = np.hypot(w[:nf] * z[:nf], zd[:nf])                       # sqrt(2 E) of each mode
    amp_h = np.hypot(w[nf:] * z[nf + nr:], zd[nf + nr:])
    top = max(float(amp_f.max(initial=0.0)), float(amp_h.max(initial=0.0)))
    floor = floor_frac * top
    r, size = 0.0, 0.0
    big = (amp_h >= resolve_frac * top) & (w[nf:] <= resolve_max)    # modes above the cut-off that
    if top > 0.0 and np.any(big):                                    # carry the motion
        r = float(np.max(w[nf:][big] * np.abs(ez[nf + nr:][big]) / (atol + rtol * amp_h[big])))
    if nf:
        sig = amp_f >= floor
        if np.any(sig):
            r = max(r, float(np.max(w[:nf][sig] * np.abs(ez[:nf][sig]) / (atol + rtol * amp_f[sig]))))
        size = float(np.max(amp_f / w[:nf]))
    if nr:
        zr = np.abs(z[nf:nf + nr])
        size = max(size, float(zr.max()))
        r = max(r, float(np.max(np.abs(ez[nf:nf + nr]) / (atol + rtol * np.maximum(zr, floor_frac * size)))))
    return r
