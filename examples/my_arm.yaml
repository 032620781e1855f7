# An example parameter file for your own arm: the shipped data set with a 20 t payload
# and the elbow bent 30 deg. Only the keys you change are needed; every other value is the
# shipped default (srms_core/data/default.yaml, msg_docs/parameters.md lists every key with
# its unit and allowed range). The same file serves the CLI (--params examples/my_arm.yaml)
# and the nodes (--ros-args --params-file examples/my_arm.yaml).
/**:
  ros__parameters:
    payload:
      mass: 20000.0              # kg
      inertia: 2.7e+5            # kg m^2 about its centre of mass
    configuration:
      locked: [true, false, true]  # 1-0-1: elbow brake released
      theta_deg: [90.0, 30.0, 0.0]
