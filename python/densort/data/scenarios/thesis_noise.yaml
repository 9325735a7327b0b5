# Scenario "thesis_noise": the thesis scenario (thesis.yaml: 1 kg payload,
# friction, quantised encoders, the scaled a-priori model) with current noise:
# the motor current that flows differs from the command by white Gaussian noise
# of 0.002 A standard deviation on every joint (0.1-0.25 % of the current limits;
# 0.091, 0.122, 0.053, 0.042, 0.042, 0.042 N m of joint torque through G Kt). The
# identification's done-when bounds are measured on it (docs/identification.md).
name: thesis_noise
description: >
  The thesis scenario plus 0.002 A of white current noise per joint.
plant:
  robot: vp6242.urdf
  drive: vp6242_drive.yaml
  payload: {mass: 1.0, com: [0, 0, 0.02], inertia: [3.58e-4, 3.58e-4, 4.5e-4, 0, 0, 0]}
  coulomb_smoothing: 0.02
  substeps: 2
  quantise_encoders: true
  current_noise_A: 0.002
  current_noise_seed: 1
model:
  robot: vp6242.urdf
  drive: vp6242_drive.yaml
  mass_scale: [0.85, 1.15, 0.80, 1.20, 0.90, 1.10]
  friction: false
estimator:
  cutoff_hz: 100
  order: 1
dt: 0.001
