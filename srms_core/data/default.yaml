# Default SRMS data set (paper Section 5, J. Sound Vib. 307 (2007) 265-279),
# completed as described in msg_docs/dataset.md (where each value comes from, and why)
# and docs/reproduction.md.
# ROS 2 parameter-file layout: the same file serves the core CLI and the nodes
# (`--ros-args --params-file default.yaml`).  SI units; angles in degrees only
# where the name ends in `_deg`.
/**:
  ros__parameters:
    link1:                       # upper arm, O1 -> O2
      length: 6.37               # m, commonly quoted SRMS upper-arm length
      mass_per_length: 2.7       # kg/m, calibrated (weakly identified, 2..15 fit alike)
      flexural_rigidity: 4.0e+6   # N m^2, calibrated
    link2:                       # lower arm, O2 -> O3
      length: 7.06               # m, commonly quoted SRMS lower-arm length
      mass_per_length: 2.7       # kg/m, calibrated
      flexural_rigidity: 2.1e+6   # N m^2, calibrated (EI1 = EI2 does not fit)
    end_effector:
      length: 2.0                # m (L3), calibrated; rigid and massless
    payload:
      mass: 30000.0              # kg (Mp), paper
      inertia: 4.0e+5             # kg m^2 about G (Ip), paper
      offset: 2.0                # m (a), G beyond the end effector, paper
    shuttle:
      mass: 7.0e+4                # kg (Ms); printed 7e5 is a typesetting error (msg_docs/dataset.md)
      inertia: 1.0e+6             # kg m^2 about its centre of mass (Is), paper
      offset: 14.0               # m (Delta_y), CM from O1 along the Shuttle axis, paper
    joints:                      # shoulder (O1), elbow (O2), wrist (O3)
      locked_stiffness: [1.0e+6, 1.0e+6, 2.4e+5]    # N m/rad, brake on, paper
      unlocked_stiffness: [1.0e-3, 1.0e-3, 1.0e-3]  # N m/rad, back-driven, paper ("very small")
      gear_inertia: [1188.0, 556.0, 0.0]         # kg m^2 output side, acts when unlocked, paper
    configuration:
      locked: [true, true, true]  # paper notation 1-1-1 (joint 1 first)
      base: fixed                 # fixed | free
      theta_deg: [90.0, 0.0, 0.0] # shuttle axis->link1, link1->link2, link2->end effector
