"""The comparison every simulator-against-reference test makes: the payload-centre
deflection history of a simulator on the reference's sample times, and its peak and RMS
errors relative to the reference's peak (test_dynamics_reference, test_mode_campaign,
test_shaping_reference)."""
import math

import numpy as np


def deflection_history(sim, t) -> np.ndarray:
    """(n, 2) in-plane payload-centre deflection [m] of ``sim`` at the times ``t`` (t[0] its
    present time), advancing it to t[-1]."""
    first = sim.state().tip_deflection[:2]
    out = sim.history(float(t[-1]), t[1:])           # arrays: no SimState per sample
    return np.vstack([first, out.tip_deflection[:, :2]])


def errors(ref, got) -> tuple[float, float]:
    """(peak error, RMS error) of the history ``got`` against ``ref`` (n, 2), both relative
    to the reference's peak deflection: peak |got| / peak |ref| - 1, RMS |got - ref| / peak |ref|."""
    peak_ref = np.linalg.norm(ref, axis=1).max()
    return (float(np.linalg.norm(got, axis=1).max() / peak_ref - 1.0),
            math.sqrt(np.mean(np.sum((got - ref) ** 2, axis=1))) / peak_ref)
