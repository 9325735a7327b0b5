# Scenario "thesis_dh": the thesis scenario (thesis.yaml) with the controller's
# model built on the dissertation's own kinematics, App. A's standard-DH table
# (a3 = -0.088 m, d4 = 0.197 m as printed, 18.4 mm off the public geometry), in
# native angles (vp6242_thesis_dh_native.yaml). The dissertation's controllers
# evaluated that table through the Robotics Toolbox (§7.1-7.2); the thesis-exact
# runs use this scenario (docs/experiments.md). Same model error otherwise: link
# masses and inertias scaled by [0.85, 1.15, 0.80, 1.20, 0.90, 1.10], no friction,
# no payload. Fields: see thesis.yaml.
name: thesis_dh
description: >
  Plant: estimated VP6242 parameters plus a 1.0 kg payload at the flange. Controller
  model: App. A's DH kinematics (native angles) with the same estimated inertias, link
  masses and inertias scaled by [0.85, 1.15, 0.80, 1.20, 0.90, 1.10], no friction, no
  payload. Encoders quantised per Table 6.1; velocity estimated from positions.
plant:
  robot: vp6242.urdf
  drive: vp6242_drive.yaml
  payload: {mass: 1.0, com: [0, 0, 0.02], inertia: [3.58e-4, 3.58e-4, 4.5e-4, 0, 0, 0]}
  coulomb_smoothing: 0.02
  substeps: 2
  quantise_encoders: true
model:
  robot: vp6242_thesis_dh_native.yaml
  drive: vp6242_drive.yaml
  mass_scale: [0.85, 1.15, 0.80, 1.20, 0.90, 1.10]
  friction: false
estimator:       # 1st-order difference + low-pass, corner exactly at 100 Hz (docs/model.md)
  cutoff_hz: 100
  order: 1
dt: 0.001
