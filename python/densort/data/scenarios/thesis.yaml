# The standard uncertainty scenario "thesis" (dissertation §7, docs/experiments.md).
#
# How to write your own: copy this file and change any field. Paths are
# relative to this folder, then to the data folder above it.
#   plant:  the TRUE robot the simulation integrates.
#     robot, drive        model files (URDF or DH YAML; drive YAML)
#     base_link, tip_link URDF chain ends (default base_link, flange)
#     payload             rigid body on the flange: mass [kg], com [m] (flange
#                         frame), inertia about the COM [ixx iyy izz ixy ixz iyz]
#     coulomb_smoothing   tanh velocity scale of the plant's Coulomb friction [rad/s]
#     substeps            RK4 steps per control period (2: CT+PID peaks agree to
#                         4 digits with 1, 4 and 8 sub-steps)
#     quantise_encoders   quantise the reported positions per Table 6.1
#     integrator          rk4 (default) | rk4_frozen_inertia | rk4_frozen_rigid_body:
#                         how a sub-step evaluates the dynamics (plant.hpp, docs/sweeps.md)
#   plant uncertainty (robustness sweeps, docs/sweeps.md; all optional):
#     mass_scale          per-link factor on the TRUE robot's mass and inertia (COM unchanged)
#     friction_scale      per-joint factor on its viscous and Coulomb friction
#     delay_cycles        the torque commanded in period k acts in period k + this (0..16)
#     encoder_noise_counts, encoder_noise_seed   white noise on each encoder reading
#                         [counts, std], before quantisation
#     current_noise_A, current_noise_seed        white noise on each motor current [A, std]
#   model:  what the CONTROLLER believes.
#     robot, drive        model files
#     mass_scale          per-link factor on mass and inertia (COM unchanged)
#     friction            false: the controller's model has no friction
#     payload             the payload the controller believes in (omit: none)
#   estimator.cutoff_hz   velocity low-pass corner [Hz], discretised exactly (0 = raw difference)
#   estimator.order       finite difference: 1 backward (lag dt/2), 2 second-order
#   dt                    control period [s]
name: thesis
description: >
  Plant: estimated VP6242 parameters (docs/model.md) plus a 1.0 kg payload at the
  flange. Controller model: link masses and inertias scaled by
  [0.85, 1.15, 0.80, 1.20, 0.90, 1.10], no friction, no payload. Encoders
  quantised per Table 6.1; velocity estimated from positions.
plant:
  robot: vp6242.urdf
  drive: vp6242_drive.yaml
  payload: {mass: 1.0, com: [0, 0, 0.02], inertia: [3.58e-4, 3.58e-4, 4.5e-4, 0, 0, 0]}
  coulomb_smoothing: 0.02
  substeps: 2
  quantise_encoders: true
model:
  robot: vp6242.urdf
  drive: vp6242_drive.yaml
  mass_scale: [0.85, 1.15, 0.80, 1.20, 0.90, 1.10]
  friction: false
estimator:       # 1st-order difference + low-pass, corner exactly at 100 Hz (docs/model.md)
  cutoff_hz: 100
  order: 1
dt: 0.001
