"""Input shaping: impulse trains that cancel the residual vibration of the modes a
joint's drive excites, between the simulator (``sim``) and the studies.

- ``shapers``: ZV, ZVD, EI, their convolution and band cascades, the residual vibration
  V(omega) of an impulse train;
- ``multimode``: simultaneous multi-mode ZV/ZVD trains (one linear programme for every mode's
  conditions, shorter than the convolution);
- ``participation``: which modes a released joint's drive excites (linearised reduced model,
  closed loop of the rate or position servo), and their frequencies and damping;
- ``design``: the shaper of one joint's drive: modes above the participation tolerance, over
  the band the path sweeps and a frequency spread;
- ``profile``: :class:`ShapedProfile`, a base command convolved with a shaper (a Profile).

The names below load on first use (:mod:`srms_core.exports`); docs/shaping.md has the results.
"""
from ..exports import lazy_exports

#: submodule -> its public names
PUBLIC = {
    "shapers": ("Shaper", "zv", "zvd", "ei", "convolve", "residual", "band_shaper"),
    "multimode": ("simultaneous_shaper", "MultiModeResult"),
    "participation": ("mode_participation", "ModeParticipation"),
    "design": ("design_shaper", "ShaperDesign", "PARTICIPATION_TOL"),
    "profile": ("ShapedProfile", "sample_profile"),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, PUBLIC)
