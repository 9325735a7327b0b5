# Scenario "exact": the controller's model is the plant (same parameters, same
# friction law, no payload on either), encoders not quantised. With no initial
# error, computed torque + PID then tracks to 0.0004 deg (the controller's
# half-step prediction removes the zero-order hold's O(dt) bias).
# Fields: see thesis.yaml.
name: exact
description: Controller model identical to the plant; ideal encoders.
plant:
  robot: vp6242.urdf
  drive: vp6242_drive.yaml
  coulomb_smoothing: 0.02
  substeps: 2
  quantise_encoders: false
model:
  robot: vp6242.urdf
  drive: vp6242_drive.yaml
  friction: true
estimator:       # ideal encoders: nothing to filter; 2nd-order difference has no lag to O(dt^2)
  cutoff_hz: 0
  order: 2
dt: 0.001
