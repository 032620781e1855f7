"""Deflected outline of the arm: the one geometry behind the report figures, the modal
node's ``~/mode_shapes`` and the simulator node's ``~/arm_shape``.

:func:`deflected_outline` takes

* an :class:`~srms_core.model.arm.ArmModel`: the undeformed arm at its joint angles;
* a :class:`~srms_core.modes.shapes.ModeSet` and a mode index: the undeformed arm plus
  ``scale`` times the mode (exact link shapes with their axial translation, the
  exact wrist displacement and the exact payload motion ``ModeSet.payload_motion``:
  displacement of the payload centre G and rotation phi_P; no slope of samples);
* a :class:`~srms_core.sim.simulator.Simulator` (or its :class:`~srms_core.sim.simulator.SimState`
  with the reduced model): the arm of that state, exact (link shapes of the reduced
  model, foreshortening, joint-spring deflection), in the Shuttle body frame with
  the origin at the shoulder O1; ``scale`` magnifies the elastic part about the
  rigid arm at the same joint angles (1 = as simulated).

Every outline is in the base frame (x along the Shuttle axis, y in the arm plane,
O1 at the origin), metres and radians.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.arm import ArmModel
from ..model.geometry import rigid_arm, to_base_frame, unit_vectors
from ..model.validation import integer, number
from ..modes.shapes import ModeSet
from ..reduced.tangent_model import ReducedModel
from .simulator import Simulator

__all__ = ["ArmOutline", "deflected_outline"]


@dataclass(frozen=True)
class ArmOutline:
    """Centre lines and points of the (deflected) arm, base frame [m, rad].

    Attributes
    ----------
    links : (link 1 (n, 2), link 2 (n, 2))
        Centre lines from the root joint to the tip (O1 -> O2, O2 -> O3).
    joints : (3, 2)
        O1, O2, O3.
    end_effector : (2, 2)
        O3 and the end-effector tip (O3 + L3 along the end effector).
    payload : (2,)
        Payload centre G.
    payload_angle : float
        Absolute angle of the end effector / payload axis [rad] (x axis = 0).
    rigid_payload_angle : float
        The same of the undeformed arm (the joint angles summed).
    scale : float
        Factor of the drawn deflection (the mode's or the state's elastic part).
    """

    links: tuple
    joints: np.ndarray
    end_effector: np.ndarray
    payload: np.ndarray
    payload_angle: float
    rigid_payload_angle: float
    scale: float

    @property
    def payload_rotation(self) -> float:
        """Drawn payload rotation relative to the undeformed arm [rad]."""
        return self.payload_angle - self.rigid_payload_angle

    def polyline(self) -> np.ndarray:
        """One line O1 -> O2 -> O3 -> G, shape (2n + 2, 2) (link samples, then O3 and G)."""
        return np.vstack([self.links[0], self.links[1], self.end_effector[:1], self.payload[None]])


def _rigid(arm: ArmModel, theta, n: int):
    """Undeformed geometry at joint angles theta: link samples, joints, ee tip, G, angles."""
    r = rigid_arm(arm, theta)
    links, xs = r.centre_lines(arm, n)
    return links, r.joints, r.end_effector_tip, r.payload_centre, r.alpha, xs


def _mode(ms, mode: int, scale: float | None, amplitude: float | None, n: int) -> ArmOutline:
    arm = ms.arm
    links, o, ee, g, alpha, xs = _rigid(arm, arm.theta, n)
    axial = ms.axial_translation(mode)
    E, N = zip(*(unit_vectors(a) for a in alpha))
    d_links = [np.outer(ms.link_shape(mode, k + 1, xs[k]), N[k]) + axial[k] * E[k] for k in range(2)]
    d_o3 = np.asarray(ms.o3_translation(mode), float)
    ux, uy, phi_p = (float(v) for v in ms.payload_motion(mode))
    d_g = np.array([ux, uy])
    d_ee = d_o3 + phi_p * arm.L3 * N[2]  # the end effector turns with the payload (rigid)
    if scale is None:
        peak = max(float(np.max(np.linalg.norm(d, axis=-1))) for d in d_links + [d_o3, d_ee, d_g])
        scale = amplitude / peak if peak > 0 and math.isfinite(peak) else 0.0
    joints = o + scale * np.array([d_links[0][0], d_links[1][0], d_o3])
    return ArmOutline(links=tuple(links[k] + scale * d_links[k] for k in range(2)), joints=joints,
                      end_effector=np.array([o[2] + scale * d_o3, ee + scale * d_ee]), payload=g + scale * d_g,
                      payload_angle=float(alpha[2] + scale * phi_p), rigid_payload_angle=float(alpha[2]),
                      scale=float(scale))


def _state(model, q, scale: float, n: int) -> ArmOutline:
    """Exact outline of the reduced model's coordinates q, in the Shuttle body frame at O1."""
    arm, lay = model.arm, model.layout
    q = np.asarray(q, float)
    p = model.points(q)
    alpha = p["alpha"]
    phi = float(q[2]) if model.free else 0.0

    def body(pts):
        return to_base_frame(pts, p["O1"], phi)

    theta = q[lay.theta]
    r_links, r_o, r_ee, r_g, r_alpha, xs = _rigid(arm, theta, n)
    roots = (p["O1"], p["O2"])
    tips = (p["O2"], p["O3"])
    lines = []
    for k, (eta, shapes) in enumerate(((q[lay.eta1], model.basis.shapes[0]), (q[lay.eta2], model.basis.shapes[1]))):
        x = xs[k]
        w = sum((e * sh(x) for e, sh in zip(eta, shapes)), np.zeros_like(x))
        along, normal = unit_vectors(alpha[k])
        line = roots[k] + np.outer(x, along) + np.outer(w, normal)
        # foreshortening moves the tip back along the link; spread it as the slope does
        # (0 at the root), so that the line ends at the next joint exactly
        short = line[-1] - tips[k]
        if np.any(short):
            wd = sum((e * sh(x, 1) for e, sh in zip(eta, shapes)), np.zeros_like(x))
            cum = np.concatenate([[0.0], np.cumsum(0.5 * (wd[1:] ** 2 + wd[:-1] ** 2) * np.diff(x))])
            share = cum / cum[-1] if cum[-1] > 0 else x / x[-1]
            line = line - np.outer(share, short)
        lines.append(body(line))
    rigid_angle = float(r_alpha[2])
    exact = {"links": lines, "joints": body(np.array([p["O1"], p["O2"], p["O3"]])),
             "ee": body(np.array([p["O3"], p["ee"]])), "G": body(p["G"])[0], "angle": float(alpha[2] - phi)}
    if scale != 1.0:  # magnify the elastic part about the rigid arm at the same joint angles
        exact = {"links": [r + scale * (d - r) for r, d in zip(r_links, exact["links"])],
                 "joints": r_o + scale * (exact["joints"] - r_o),
                 "ee": np.array([r_o[2], r_ee]) + scale * (exact["ee"] - np.array([r_o[2], r_ee])),
                 "G": r_g + scale * (exact["G"] - r_g),
                 "angle": rigid_angle + scale * (exact["angle"] - rigid_angle)}
    return ArmOutline(links=tuple(exact["links"]), joints=exact["joints"], end_effector=exact["ee"],
                      payload=exact["G"], payload_angle=exact["angle"], rigid_payload_angle=rigid_angle,
                      scale=float(scale))


def state_coordinates(model, state) -> np.ndarray:
    """The reduced model's coordinates q of a SimState (Shuttle pose, joint angles, elastic)."""
    parts = ([state.shuttle_pose] if model.free else []) + [state.theta, state.modal]
    return np.concatenate(parts)


def deflected_outline(source, mode: int = 0, scale: float | None = 1.0, *, amplitude: float | None = None,
                      state=None, n: int = 41) -> ArmOutline:
    """The deflected arm of ``source`` (see the module docstring).

    Parameters
    ----------
    source : ArmModel, ModeSet, Simulator or ReducedModel (with ``state``)
    mode : int
        Mode index (0-based) of a ModeSet.
    scale : float or None
        Factor of the deflection; ``None`` with ``amplitude``: the scale that makes the
        largest drawn displacement ``amplitude`` metres (a ModeSet only).
    state : SimState, optional
        With a ReducedModel ``source``: the state to draw (default: a Simulator's current one).
    n : int >= 2
        Samples per link.
    """
    n = integer("n", n, 2)
    if scale is None and amplitude is None:
        raise ValueError("give scale or amplitude")
    if scale is not None:
        scale = number("scale", scale)
    elif isinstance(source, ModeSet):
        amplitude = number("amplitude", amplitude, 0.0, low_open=True, unit="m")
    if isinstance(source, ArmModel):
        links, o, ee, g, alpha, _ = _rigid(source, source.theta, n)
        return ArmOutline(links=links, joints=o, end_effector=np.array([o[2], ee]), payload=g,
                          payload_angle=float(alpha[2]), rigid_payload_angle=float(alpha[2]), scale=0.0)
    if isinstance(source, ModeSet):
        return _mode(source, mode, scale, amplitude, n)
    if scale is None:
        raise ValueError("a simulator state takes a scale (1 = as simulated), not an amplitude")
    if isinstance(source, Simulator):
        model = source.model
        return _state(model, state_coordinates(model, state or source.state()), scale, n)
    if isinstance(source, ReducedModel):
        if state is None:
            raise ValueError("a ReducedModel needs the state to draw")
        return _state(source, state_coordinates(source, state), scale, n)
    raise ValueError(f"source must be an ArmModel, ModeSet, Simulator or ReducedModel, got {type(source).__name__}")
