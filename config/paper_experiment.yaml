# The paper's experiment (Wang et al., Symmetry 2022, Section 4), with every choice the paper
# leaves open stated here. Keys and units: README, "Scenario files"; `experiment --list-keys`.
name: paper_experiment
description: >
  NURBS lemniscate (Eqs. 34-36, rational reading of Eq. 36) against the five-order polynomial
  comparison paths through the same 316 via points, all tracked by the local-task-frame
  cross-coupled controller (Eqs. 24-33), on an ideal and a realistic simulated SR4C arm;
  baseline controllers on the NURBS path for comparison.
defaults:
  path:
    parametrisation: rational   # Eq. 36 as printed is imaginary on half the points
    n_points: 316
    degree: 3
    x_mm: 420.0
    center_z_mm: 715.0
    a_mm: 100.0
    via_points: control_points  # the quintics pass through the NURBS control points
  time_law:
    # Not in the paper. Constant feed along arc length with jerk-limited start and stop: the
    # paper's u = t / T starts with a velocity step (the NURBS parametric speed at the ends is
    # 3.7x the median) whose transient dominates every maximum; see the *_linear_law runs.
    type: constant_feed
    feed_mm_s: 50.0
    accel_mm_s2: 500.0
    jerk_mm_s3: 10000.0
    duration_s: 10.5            # linear law only: the same mean feed, ~50 mm/s on ~524 mm
    settle_s: 0.1
  tool:
    pitch_deg: 45.0             # tool pitched 45 deg about world y: cond(J) stays small
  robot:
    # Not in Table 2: reflected rotor inertia of 50:1 drives with small servo motors
    # (rotor 1e-6..4e-6 kg m^2 x 2500). Without it the wrist links (1e-4 kg m^2) have almost
    # no inertia and friction alone sets a millimetre contour error (README, "Results").
    armature_kg_m2: [0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025]
  rates:
    control_hz: 1000
    plant_hz: 5000
  controller:
    type: local_frame_ccc
    model_mass_scale: 1.0
    velocity_source: filter
    velocity_filter_hz: 200.0
    local_frame_ccc:            # gains of the paper's law (each law has its own namespace)
      contour_bandwidth_hz: 20.0
      tangent_bandwidth_hz: 10.0
      damping_ratio: 1.0
      contour_integral_gain_per_s: 0.0
      orientation_bandwidth_hz: 10.0
  plant:
    preset: realistic
    seed: 1
  metrics:
    settle_window_s: 0.0
runs:
  - name: nurbs_realistic
    path: {type: nurbs}
  - name: quintic_rest_to_rest_realistic
    path: {type: quintic_rest_to_rest}
    time_law: {type: linear}    # stops at every via point: no arc-length law exists
  - name: quintic_spline_realistic
    path: {type: quintic_spline}
  - name: nurbs_ideal
    path: {type: nurbs}
    plant: {preset: ideal}
  - name: quintic_rest_to_rest_ideal
    path: {type: quintic_rest_to_rest}
    time_law: {type: linear}
    plant: {preset: ideal}
  - name: quintic_spline_ideal
    path: {type: quintic_spline}
    plant: {preset: ideal}
  - name: nurbs_ideal_linear_law
    path: {type: nurbs}
    time_law: {type: linear}
    plant: {preset: ideal}
  - name: nurbs_realistic_model_error
    path: {type: nurbs}
    controller: {model_mass_scale: 1.2}
  - name: nurbs_realistic_cartesian_ct
    path: {type: nurbs}
    controller: {type: cartesian_ct}
  - name: nurbs_realistic_classic_ccc
    path: {type: nurbs}
    controller: {type: classic_ccc}
  - name: nurbs_realistic_joint_pd
    path: {type: nurbs}
    controller: {type: joint_pd}
  # What sets the realistic contour error: each non-ideality alone, and integral action.
  - name: nurbs_friction_only
    path: {type: nurbs}
    plant: {preset: ideal, friction: 'on'}
  - name: nurbs_realistic_without_friction
    path: {type: nurbs}
    plant: {friction: 'off'}
  - name: nurbs_realistic_integral
    path: {type: nurbs}
    controller: {local_frame_ccc: {contour_integral_gain_per_s: 40.0}}
  # Friction compensation (issue 7). The plant keeps its friction (plant.coulomb_friction_nm,
  # plant.viscous_friction_nm_s_per_rad: the preset's values); the controller has its own
  # nominal model, here 20 % below the plant's (Coulomb and viscous), never the plant's own.
  # The ladder, one capability at a time: + friction feed-forward (filtered velocity) ...
  - name: nurbs_realistic_ff
    path: {type: nurbs}
    controller:
      friction_feedforward: true
      friction_model: &low_friction
        coulomb_nm: [0.32, 0.32, 0.192, 0.064, 0.064, 0.032]
        viscous_nm_s_per_rad: [0.032, 0.032, 0.024, 0.008, 0.008, 0.008]
  # ... + the model-based observer as velocity source ...
  - name: nurbs_realistic_ff_observer
    path: {type: nurbs}
    controller:
      friction_feedforward: true
      velocity_source: observer
      friction_model: *low_friction
  # ... + its disturbance estimate fed back (DOB): the recommended, compensated controller.
  - name: nurbs_realistic_compensated
    path: {type: nurbs}
    controller: &compensated
      friction_feedforward: true
      velocity_source: observer
      disturbance_compensation: true
      friction_model: *low_friction
  - name: nurbs_realistic_compensated_high
    path: {type: nurbs}
    controller:
      friction_feedforward: true
      velocity_source: observer
      disturbance_compensation: true
      friction_model:
        coulomb_nm: [0.48, 0.48, 0.288, 0.096, 0.096, 0.048]
        viscous_nm_s_per_rad: [0.048, 0.048, 0.036, 0.012, 0.012, 0.012]
  - name: nurbs_realistic_compensated_mass_error
    path: {type: nurbs}
    controller:
      <<: *compensated
      model_mass_scale: 1.2
  # A second plant: Coulomb x1.3, viscous x0.7, another noise seed; the model 20 % below it.
  - name: nurbs_realistic_compensated_friction_b
    path: {type: nurbs}
    plant:
      seed: 7
      coulomb_friction_nm: [0.52, 0.52, 0.312, 0.104, 0.104, 0.052]
      viscous_friction_nm_s_per_rad: [0.028, 0.028, 0.021, 0.007, 0.007, 0.007]
    controller:
      <<: *compensated
      friction_model:
        coulomb_nm: [0.416, 0.416, 0.2496, 0.0832, 0.0832, 0.0416]
        viscous_nm_s_per_rad: [0.0224, 0.0224, 0.0168, 0.0056, 0.0056, 0.0056]
  - name: quintic_rest_to_rest_compensated
    path: {type: quintic_rest_to_rest}
    time_law: {type: linear}
    controller: *compensated
  - name: quintic_spline_compensated
    path: {type: quintic_spline}
    controller: *compensated
  # The ideal plant with the observer as velocity source: no estimator lag (and no drive
  # delay to assume on this plant).
  - name: nurbs_ideal_observer
    path: {type: nurbs}
    plant: {preset: ideal}
    controller: {velocity_source: observer, actuator_delay_steps: 0}
  # Friction identification (issue 7, item 4): one lap of nurbs_realistic with a 50 Hz DOB
  # and no feed-forward, Coulomb and viscous fitted per joint on the disturbance estimate
  # (`identify_friction --run nurbs_realistic --observer-hz 50 --out
  # config/identified_friction.yaml`, which wrote that file); then fed forward with the DOB.
  # The identified model is within 1 % of the plant's, so the DOB has little left to estimate
  # and a 50 Hz observer feeds back less measurement noise than the 200 Hz one that a model
  # 20 % off needs (README, "Friction compensation").
  - name: nurbs_realistic_identified
    path: {type: nurbs}
    controller:
      <<: *compensated
      friction_model: {file: identified_friction.yaml}
      observer: {bandwidth_hz: 50.0}
  # Learning over laps (item 5): ten laps of the lemniscate, each from rest to rest, on top of
  # the compensated controller (model 20 % below the plant's friction); the feed-forward is
  # learned in the local frame with gamma 0.5 and a 40 Hz zero-phase Q-filter.
  - name: nurbs_realistic_ilc
    path: {type: nurbs}
    time_law: {laps: 10}
    controller:
      <<: *compensated
      learning: {gain: 0.5, cutoff_hz: 40.0}
  # A non-planar path (item 6): the lemniscate wrapped onto a 150 mm cylinder (torsion up to
  # 87 /m, config/lemniscate_cylinder.yaml), the compensated controller (model 20 % low).
  - name: cylinder_realistic_compensated
    path: {type: file, file: lemniscate_cylinder.yaml}
    controller: *compensated
  # Online friction adaptation (issue 22): the compensated controller, model 20 % low, whose
  # feed-forward's Coulomb and viscous values are estimated during the run (recursive least
  # squares on the DOB's estimate, controller.adaptation.*); two laps, the second adapted.
  # A joint's DOB goes from 200 to 100 Hz once its estimate has settled (2 s of informative
  # samples): the adapted feed-forward leaves it little to follow, and a slower DOB feeds back
  # less encoder noise (bench/RESULTS.md, 2026-12-24, the friction grid with and without).
  - name: nurbs_realistic_adaptive
    path: {type: nurbs}
    time_law: {laps: 2}
    controller: &adaptive
      <<: *compensated
      friction_adaptation: true
      adaptation: {settled_observer_hz: 100.0}
  # The identified model with the observer's gains from a steady-state Kalman filter
  # (controller.kalman.*: the encoder's noise and step, the disturbance's random walk, here
  # slow: 0.001 N m/sqrt(s)). The Coulomb feed-forward's sign is sharp (tanh over 1e-5 rad/s):
  # with the default 1e-4 it lags each reversal's friction step, which a slow filter cannot
  # catch (1.65 / 0.352 um against 0.788 / 0.213, bench/RESULTS.md, 2026-12-24).
  - name: nurbs_realistic_kalman
    path: {type: nurbs}
    controller:
      <<: *compensated
      friction_model: {file: identified_friction.yaml, smoothing_velocity_rad_s: 1.0e-5}
      velocity_source: kalman
      kalman: {disturbance_noise_nm: 0.001}
  # Adaptation on a plant with Stribeck friction (static friction 1.5 x Coulomb, decaying
  # over 0.01 rad/s), which none of the controller's models has. The DOB stays at 200 Hz:
  # slowed once the estimate settles (as in nurbs_realistic_adaptive) it cannot follow the
  # breakaways the model lacks (23.9 / 3.21 um against 14.3 / 1.97, bench/RESULTS.md).
  - name: nurbs_stribeck_adaptive
    path: {type: nurbs}
    time_law: {laps: 2}
    plant:
      stribeck_nm: [0.2, 0.2, 0.12, 0.04, 0.04, 0.02]
      stribeck_velocity_rad_s: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
    controller:
      <<: *compensated
      friction_adaptation: true
