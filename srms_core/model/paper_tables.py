"""The paper's published numbers (J. Sound Vib. 307 (2007) 265-279), as printed.

Reference values to compare against, with the paper's two-decimal rounding;
nothing in the code computes from them.
"""

#: Table 1: fundamental frequency omega_1 [rad/s], theta = (90, 0, 0) deg,
#: joint configuration (1 = locked, joint 1 first) -> (free base, fixed base).
TABLE1 = {
    "0-0-0": (30.94, 34.04),
    "0-0-1": (5.11, 6.04),
    "0-1-0": (18.37, 22.44),
    "1-0-0": (10.59, 13.33),
    "0-1-1": (0.84, 0.83),
    "1-0-1": (1.05, 1.02),
    "1-1-0": (0.46, 0.40),
    "1-1-1": (0.31, 0.17),
}

#: Table 2: fixed base, joints 1-0-1, theta1 = 90, theta3 = 0; theta2 [deg] -> (omega_det, omega_Lag) [rad/s]
TABLE2 = {0.0: (1.02, 1.02), 30.0: (0.98, 0.98), 60.0: (0.82, 0.82), 90.0: (0.73, 0.73)}

#: Table 3: fixed base, joints 1-1-0, theta1 = 90, theta2 = 0; theta3 [deg] -> (omega_det, omega_Lag) [rad/s]
TABLE3 = {0.0: (0.40, 0.40), 30.0: (0.33, 0.34), 60.0: (0.27, 0.29), 90.0: (0.27, 0.27)}

#: Table 4: magnitude of the normalised generalised mass matrix, free base, three exact modes
TABLE4 = ((1.0, 1e-5, 1e-3), (1e-5, 1.0, 1e-2), (1e-3, 1e-2, 1.0))

#: Rounding of the printed values [rad/s]
ROUNDING = 0.005
