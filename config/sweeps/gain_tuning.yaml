# Which contour bandwidth and which disturbance-observer pole are best for the compensated
# controller on the realistic plant (friction model 20 % below the plant's)? The contour loop's
# natural frequency from 10 to 40 Hz against the observer's pole from 50 to 800 Hz (log).
# Full run of the NURBS lemniscate at 50 mm/s, noise seed 1.
# `experiment sweep config/sweeps/gain_tuning.yaml`
name: gain_tuning
description: >
  Contour bandwidth (controller.local_frame_ccc.contour_bandwidth_hz) against the DOB pole
  (controller.observer.bandwidth_hz) of nurbs_realistic_compensated, 11 x 9 points.
base:
  scenario: ../paper_experiment.yaml
  run: nurbs_realistic_compensated
axes:
  - key: controller.local_frame_ccc.contour_bandwidth_hz
    range: {from: 10.0, to: 40.0, count: 11}
  - key: controller.observer.bandwidth_hz
    range: {from: 50.0, to: 800.0, count: 9, spacing: log}
map:
  metric: contour_commanded_rms_um
  target_um: 1.5
  best: 10
