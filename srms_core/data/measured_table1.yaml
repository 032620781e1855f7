# Example measurement file for `python -m srms_core calibrate --measured ...`
# (format: msg_docs/calibration.md).
#
# Provenance: the fixed-base fundamental frequencies printed in Wiedemann et al.,
# J. Sound Vib. 307 (2007) 265-279 -- the entries the shipped data set was calibrated
# to (msg_docs/dataset.md): Table 1 (theta = 90, 0, 0 deg) for the joint
# configurations 0-1-1, 1-0-1, 1-1-0, 1-1-1, and Table 2 (joints 1-0-1, theta2 sweep).
# The paper prints two decimals, so the uncertainty is the rounding, half the last
# digit: 0.005 rad/s (a bound; the standard deviation of a rounding error is
# 0.005/sqrt(3) = 0.0029 rad/s, so 0.005 is conservative).
#
# 1-0-1 at theta = (90, 0, 0) is the same case in Table 1 and in Table 2 (both 1.02):
# it is listed once. Listing it twice would count one printed number as two
# independent measurements and halve its variance.
#
# Not listed: the free-base entries and the stiff high-frequency configurations
# 0-0-0, 0-0-1, 0-1-0, 1-0-0, which no consistent model reproduces
# (docs/reproduction.md), and Table 3 (theta3 sweep), whose 30 and 60 deg values
# resist any consistent parameter set.
sigma_rad_s: 0.005          # default 1-sigma for cases without their own [rad/s]
cases:
  - {label: "Table 1 0-1-1 fixed", joints: 0-1-1, base: fixed, theta_deg: [90, 0, 0], mode: 1, omega_rad_s: 0.83}
  - {label: "Table 1/2 1-0-1 fixed", joints: 1-0-1, base: fixed, theta_deg: [90, 0, 0], mode: 1, omega_rad_s: 1.02}
  - {label: "Table 1 1-1-0 fixed", joints: 1-1-0, base: fixed, theta_deg: [90, 0, 0], mode: 1, omega_rad_s: 0.40}
  - {label: "Table 1 1-1-1 fixed", joints: 1-1-1, base: fixed, theta_deg: [90, 0, 0], mode: 1, omega_rad_s: 0.17}
  - {label: "Table 2 theta2=30", joints: 1-0-1, base: fixed, theta_deg: [90, 30, 0], mode: 1, omega_rad_s: 0.98}
  - {label: "Table 2 theta2=60", joints: 1-0-1, base: fixed, theta_deg: [90, 60, 0], mode: 1, omega_rad_s: 0.82}
  - {label: "Table 2 theta2=90", joints: 1-0-1, base: fixed, theta_deg: [90, 90, 0], mode: 1, omega_rad_s: 0.73}
