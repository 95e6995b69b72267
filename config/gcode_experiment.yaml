# Paths a machine builder has: a G-code program from CAM and a measured point list, placed in
# the SR4C's workspace and followed by the compensated controller on the realistic plant.
# Keys: README, "Your path: G-code and point lists"; `experiment --list-keys`.
name: gcode_experiment
description: >
  The shipped pocket outline (G-code: lines and arcs, F per block) and the measured profile
  (360 points, CSV in mm, fitted within 5 um) on the SR4C, each placed in the paper's plane
  x = 420 mm centred at z = 715 mm with the tool pitched 45 deg, tracked by the local-task-frame
  cross-coupled controller with friction feed-forward, observer and disturbance compensation
  on the realistic plant (the paper experiment's nurbs_realistic_compensated).
defaults:
  path:
    # where the anchor (the centre of the path's bounding box) lands, and the path's plane:
    # program +Z towards the robot (-x), program +X along -y, so program +Y is up (+z)
    center_m: [0.42, 0.0, 0.715]
    anchor: center
    normal: [-1.0, 0.0, 0.0]
    x_axis: [0.0, -1.0, 0.0]
  time_law:
    type: constant_feed         # G-code: the F words set each block's feed
    feed_mm_s: 50.0             # points: one feed
    accel_mm_s2: 500.0
    jerk_mm_s3: 10000.0
    settle_s: 0.1
  tool:
    pitch_deg: 45.0
  robot:
    armature_kg_m2: [0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025]
  rates:
    control_hz: 1000
    plant_hz: 5000
  controller:
    type: local_frame_ccc
    model_mass_scale: 1.0
    friction_feedforward: true
    velocity_source: observer
    disturbance_compensation: true
    velocity_filter_hz: 200.0
    local_frame_ccc:
      contour_bandwidth_hz: 20.0
      tangent_bandwidth_hz: 10.0
      damping_ratio: 1.0
      contour_integral_gain_per_s: 0.0
      orientation_bandwidth_hz: 10.0
    friction_model:             # the controller's nominal friction, 20 % below the plant's
      coulomb_nm: [0.32, 0.32, 0.192, 0.064, 0.064, 0.032]
      viscous_nm_s_per_rad: [0.032, 0.032, 0.024, 0.008, 0.008, 0.008]
  plant:
    preset: realistic
    seed: 1
  metrics:
    settle_window_s: 0.0
runs:
  - name: pocket_realistic_compensated
    path:
      type: gcode
      file: pocket_outline.nc   # relative to this file
      corner_tolerance_um: 20.0   # corners rounded within 20 um (the outline has none)
      normal_accel_mm_s2: 100.0   # v^2 kappa on arcs and blends at most 0.1 m/s^2
  - name: profile_realistic_compensated
    path:
      type: points
      file: measured_profile.csv
      fit_tolerance_um: 5.0     # the smoothest cubic within 5 um of every point
      closed: auto              # closed: the end gap is within two spacings
