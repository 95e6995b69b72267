# Over which plant friction does the compensated controller hold its micrometres? The plant's
# Coulomb and viscous friction each from 0.5 to 1.5 times the realistic preset (per joint, the
# whole vector scaled), while the controller keeps its nominal model 20 % below the preset
# (so from 0.8 / 0.5 = 1.6x too high to 0.8 / 1.5 = 0.53x too low). Full run of the NURBS
# lemniscate at 50 mm/s, noise seed 1. `experiment sweep config/sweeps/friction_robustness.yaml`
name: friction_robustness
description: >
  The compensated controller (friction feed-forward with a model 20 % below the preset,
  observer velocity, DOB at 200 Hz) on realistic plants whose Coulomb and viscous friction
  range from 0.5x to 1.5x the preset's, 11 x 11 points.
base:
  scenario: ../paper_experiment.yaml
  run: nurbs_realistic_compensated
axes:
  - key: plant.coulomb_friction_nm
    scale: true
    range: {from: 0.5, to: 1.5, count: 11}
  - key: plant.viscous_friction_nm_s_per_rad
    scale: true
    range: {from: 0.5, to: 1.5, count: 11}
map:
  metric: contour_commanded_rms_um
  target_um: 1.5
  best: 10
