# ROS 2 parameters of run 'nurbs_realistic', written by `experiment --emit-ros-params`.
# Every node loads this file; descriptions, units and ranges of each key:
# `experiment --list-keys` or `ros2 param describe`.
/**:
  ros__parameters:
    path.type: nurbs
    path.file: ''
    path.parametrisation: rational
    path.n_points: 316
    path.degree: 3
    path.x_mm: 420.0
    path.center_z_mm: 715.0
    path.a_mm: 100.0
    path.via_points: control_points
    path.center_m:
    - 0.42
    - 0.0
    - 0.715
    path.placement: fixed
    path.anchor: center
    path.normal:
    - -1.0
    - 0.0
    - 0.0
    path.x_axis:
    - 0.0
    - -1.0
    - 0.0
    path.corner_tolerance_um: 20.0
    path.normal_accel_mm_s2: 100.0
    path.fit_tolerance_um: 5.0
    path.closed: auto
    time_law.type: constant_feed
    time_law.duration_s: 10.5
    time_law.feed_mm_s: 50.0
    time_law.accel_mm_s2: 500.0
    time_law.jerk_mm_s3: 10000.0
    time_law.settle_s: 0.1
    time_law.laps: 1
    tool.pitch_deg: 45.0
    tool.yaw_deg: 0.0
    tool.spin_deg: 0.0
    tool.ik_seed_rad:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.6
    - 0.0
    robot.urdf_file: ''
    robot.tcp_frame: ''
    robot.armature_kg_m2:
    - 0.01
    - 0.01
    - 0.006
    - 0.0025
    - 0.0025
    - 0.0025
    rates.control_hz: 1000
    rates.plant_hz: 5000
    rates.clock_period_steps: 1
    controller.type: local_frame_ccc
    controller.model_mass_scale: 1.0
    controller.velocity_source: filter
    controller.velocity_filter_hz: 200.0
    controller.observer.bandwidth_hz: 200.0
    controller.kalman.noise_std_rad: 1.0e-06
    controller.kalman.encoder_step_rad: 9.587379924285258e-07
    controller.kalman.disturbance_noise_nm: 0.01
    controller.disturbance_compensation: false
    controller.friction_feedforward: false
    controller.actuator_delay_steps: 1
    controller.friction_adaptation: false
    controller.adaptation.memory_s: 2.0
    controller.adaptation.prior_std_fraction: 0.5
    controller.adaptation.sample_noise_nm: 0.01
    controller.adaptation.min_speed_rad_s: 0.01
    controller.adaptation.reversal_guard_s: 0.1
    controller.adaptation.max_factor: 3.0
    controller.adaptation.settled_observer_hz: 0.0
    controller.friction_model.coulomb_nm:
    - 0.4
    - 0.4
    - 0.24
    - 0.08
    - 0.08
    - 0.04
    controller.friction_model.viscous_nm_s_per_rad:
    - 0.04
    - 0.04
    - 0.03
    - 0.01
    - 0.01
    - 0.01
    controller.friction_model.smoothing_velocity_rad_s: 0.0001
    controller.friction_model.file: ''
    controller.learning.gain: 0.0
    controller.learning.cutoff_hz: 20.0
    controller.learning.filter_order: 2
    controller.null_space.rest_posture_rad:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.6
    - 0.0
    controller.null_space.bandwidth_hz: 1.0
    controller.null_space.damping_ratio: 1.0
    controller.local_frame_ccc.contour_bandwidth_hz: 20.0
    controller.local_frame_ccc.tangent_bandwidth_hz: 10.0
    controller.local_frame_ccc.damping_ratio: 1.0
    controller.local_frame_ccc.contour_integral_gain_per_s: 0.0
    controller.local_frame_ccc.tangent_integral_gain_per_s: 0.0
    controller.local_frame_ccc.integral_limit_m: 0.001
    controller.local_frame_ccc.orientation_bandwidth_hz: 10.0
    controller.local_frame_ccc.orientation_damping_ratio: 1.0
    controller.cartesian_ct.bandwidth_hz: 20.0
    controller.cartesian_ct.damping_ratio: 1.0
    controller.cartesian_ct.orientation_bandwidth_hz: 10.0
    controller.cartesian_ct.orientation_damping_ratio: 1.0
    controller.classic_ccc.axis_bandwidth_hz: 10.0
    controller.classic_ccc.damping_ratio: 1.0
    controller.classic_ccc.coupling_gain: 1.0
    controller.classic_ccc.coupling_bandwidth_hz: 20.0
    controller.classic_ccc.coupling_damping_ratio: 1.0
    controller.classic_ccc.orientation_bandwidth_hz: 10.0
    controller.classic_ccc.orientation_damping_ratio: 1.0
    controller.joint_pd.bandwidth_hz: 10.0
    controller.joint_pd.damping_ratio: 1.0
    plant.preset: realistic
    plant.friction: preset
    plant.quantisation: preset
    plant.noise: preset
    plant.actuator_delay: preset
    plant.torque_limits: preset
    plant.coulomb_friction_nm:
    - 0.4
    - 0.4
    - 0.24
    - 0.08
    - 0.08
    - 0.04
    plant.viscous_friction_nm_s_per_rad:
    - 0.04
    - 0.04
    - 0.03
    - 0.01
    - 0.01
    - 0.01
    plant.stribeck_nm:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    plant.stribeck_velocity_rad_s:
    - 0.01
    - 0.01
    - 0.01
    - 0.01
    - 0.01
    - 0.01
    plant.seed: 1
    metrics.settle_window_s: 0.0
    run_name: nurbs_realistic
