# Other arms than the SR4C (issue 21): the compensated controller of paper_experiment.yaml on
# the realistic plant, along the paper's lemniscate placed in each arm's workspace, 50 mm/s.
# The arm comes from its URDF (robot.urdf_file, robot.tcp_frame): joints, limits and inertias
# from the file; the plant's torque limits from its effort limits and its friction from its
# <dynamics> or, where that is zero (example-robot-data's UR arms), 2 % of the effort limit
# (Coulomb) and 0.002 s/rad times it (viscous). Keys and units: README, "Your arm".
name: arms_experiment
description: >
  The compensated local-frame CCC on the realistic plant of a UR5 (example-robot-data's
  ur5_robot.urdf, tool frame tool0) along the NURBS lemniscate in the plane x = 400 mm,
  centred at z = 400 mm, 50 mm/s.
defaults:
  path:
    type: nurbs
    parametrisation: rational
    n_points: 316
    degree: 3
    a_mm: 100.0
  time_law:
    type: constant_feed
    feed_mm_s: 50.0
    accel_mm_s2: 500.0
    jerk_mm_s3: 10000.0
    settle_s: 0.1
  rates:
    control_hz: 1000
    plant_hz: 5000
  controller:
    type: local_frame_ccc
    model_mass_scale: 1.0
    velocity_filter_hz: 200.0
    local_frame_ccc:
      contour_bandwidth_hz: 20.0
      tangent_bandwidth_hz: 10.0
      damping_ratio: 1.0
      contour_integral_gain_per_s: 0.0
      orientation_bandwidth_hz: 10.0
    # the compensated controller: friction feed-forward, observer velocity, DOB
    friction_feedforward: true
    velocity_source: observer
    disturbance_compensation: true
  plant:
    preset: realistic
    seed: 1
runs:
  # In front of the UR5 (its base_link frame: x forward, z up), the tool pitched 45 deg up
  # from +x as on the SR4C; the seed is an elbow-up pose facing +x. The controller's nominal
  # friction is 20 % below the plant's (the plant's: 3.0 N m / 0.3 N m s/rad on the 150 N m
  # joints, 0.56 N m / 0.056 N m s/rad on the 28 N m wrist), as in paper_experiment.yaml.
  - name: ur5_realistic_compensated
    robot:
      urdf_file: example-robot-data:ur_description/urdf/ur5_robot.urdf
      tcp_frame: tool0
    path: {x_mm: 400.0, center_z_mm: 400.0}
    tool:
      pitch_deg: 45.0
      ik_seed_rad: [0.0, -1.0, 1.5, -0.5, 1.57, 0.0]
    controller:
      friction_model:
        coulomb_nm: [2.4, 2.4, 2.4, 0.448, 0.448, 0.448]
        viscous_nm_s_per_rad: [0.24, 0.24, 0.24, 0.0448, 0.0448, 0.0448]
  # For comparison: the paper's controller (no compensation) on the same realistic plant, and
  # on the ideal plant.
  - name: ur5_realistic
    robot: &ur5
      urdf_file: example-robot-data:ur_description/urdf/ur5_robot.urdf
      tcp_frame: tool0
    path: &ur5_path {x_mm: 400.0, center_z_mm: 400.0}
    tool: &ur5_tool
      pitch_deg: 45.0
      ik_seed_rad: [0.0, -1.0, 1.5, -0.5, 1.57, 0.0]
    controller: {friction_feedforward: false, velocity_source: filter,
                 disturbance_compensation: false}
  - name: ur5_ideal
    robot: *ur5
    path: *ur5_path
    tool: *ur5_tool
    plant: {preset: ideal}
    controller: {friction_feedforward: false, velocity_source: filter,
                 disturbance_compensation: false}
  # A redundant arm: the Panda (example-robot-data's panda.urdf, 7 joints, tool frame
  # panda_hand_tcp; its fingers are locked). The seventh degree of freedom is resolved in the
  # null space of the task (a posture task towards robot.rest_posture_rad, README "Your arm").
  - name: panda_realistic_compensated
    robot:
      urdf_file: example-robot-data:panda_description/urdf/panda.urdf
      tcp_frame: panda_hand_tcp
    path: {x_mm: 500.0, center_z_mm: 400.0}
    tool:
      pitch_deg: -45.0
      ik_seed_rad: [-0.13, -0.45, 0.33, -2.64, -0.1, 2.98, 1.1]
    controller:
      null_space:
        rest_posture_rad: [-0.13, -0.45, 0.33, -2.64, -0.1, 2.98, 1.1]
      friction_model:
        coulomb_nm: [1.392, 1.392, 1.392, 1.392, 0.192, 0.192, 0.192]
        viscous_nm_s_per_rad: [0.0024, 0.0024, 0.0024, 0.0024, 0.0024, 0.0024, 0.0024]
