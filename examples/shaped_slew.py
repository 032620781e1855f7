"""A slew that does not ring: the elbow of the loaded arm (brakes 1-0-1, elbow bent 30 deg)
driven by its rate servo at 2 mrad/s for 20 s, as commanded and through a ZVD input shaper
designed from the modes the drive excites (srms_core.shaping; docs/shaping.md).

Prints the residual payload vibration (RMS of the payload-centre deflection over the 60 s
after each move) of both runs and their ratio, and exits 1 if the shaped move leaves more
than 5 % of the unshaped residual.  Run: ``python examples/shaped_slew.py``."""
import sys

from srms_core import api, default_model

SETTLE_S = 60.0          # residual window after the move [s]
RATE = "2:0.002:20"      # joint 2 (elbow), 0.002 rad/s, for 20 s


def main() -> int:
    arm = default_model().with_configuration(locked=(True, False, True), theta_deg=(90.0, 30.0, 0.0))
    shaper = api.shape_report(arm, 2, "zvd", 3, rate=RATE)
    plain = api.simulate_report(arm, 20.0 + SETTLE_S, rate=RATE)
    shaped = api.simulate_report(arm, 20.0 + shaper["added_time_s"] + SETTLE_S, rate=RATE, shaper="zvd")
    r0 = plain["summary"]["residual_vibration"]["rms_m"]
    r1 = shaped["summary"]["residual_vibration"]["rms_m"]
    modes = ", ".join(f"{m['omega_rad_s']:.3f}" for m in shaper["modes_shaped"])
    print(f"shaped modes [rad/s]: {modes}; added move time {shaper['added_time_s']:.1f} s")
    print(f"residual RMS: unshaped {r0:.3e} m, shaped {r1:.3e} m, ratio {r1 / r0:.2%}")
    return 0 if r1 <= 0.05 * r0 else 1


if __name__ == "__main__":
    sys.exit(main())
