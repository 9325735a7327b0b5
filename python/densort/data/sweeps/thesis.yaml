# Sweep spec "thesis": the dissertation's moves (every joint +45 deg in 2 s, hold, back;
# §7.1-7.2) over the uncertainty a user of a real VP6242 does not know (docs/sweeps.md).
#   densort sweep python/densort/data/sweeps/thesis.yaml      (or: densort sweep thesis)
#
# Fields (paths resolve against this folder, then densort's data folder):
#   name          letters, digits, _: the run ids are NAME.SCENARIO.CONTROLLER
#   seed          scenario k is drawn from numpy's default_rng(SeedSequence([seed, k]))
#   scenarios     how many scenarios; every controller runs on each (runs = scenarios x controllers)
#   engine        the engine config (its supervisor limits, start pose, blend time)
#   base_scenario the scenario whose controller model, estimator and encoders are kept; its
#                 plant is the one perturbed (undeclared parameters keep its values)
#   integrator, substeps  the plant's integrator (rk4 | rk4_frozen_inertia | rk4_frozen_rigid_body,
#                 plant.hpp) and sub-steps per period, over the base scenario's (docs/sweeps.md: RK4
#                 with the rigid-body terms frozen over a sub-step, at one sub-step, keeps the peak
#                 errors of RK4 at two sub-steps within 1 % on the dissertation's moves, at 2.6x the speed)
#   uncertainty   distributions: a number (fixed), {uniform: [lo, hi]}, {loguniform: [lo, hi]},
#                 {normal: [mean, sd]}, {choice: [v, ...]}; per link / joint: one (drawn
#                 independently for each) or a list of 6
#     mass_scale            factor on each TRUE link's mass and inertia (COM unchanged)
#     friction_scale        factor on each joint's viscous and Coulomb friction
#     payload_mass [kg]     on the flange; inertia about its COM = mass x the thesis payload's per kg
#     payload_com [m]       its COM in the flange frame: one distribution or [x, y, z]
#     delay_cycles          transport delay of the torque command [periods]
#     encoder_noise_counts  white noise on the encoder reading, std [counts], before quantisation
#     current_noise_A       white noise on the motor current, std [A]
#   controllers   name, controller (ct | ctpid | ctpid_vs), gains (a gains file); optional
#                 boundary_layer, beta (numbers, or 'sized': as the dissertation sized it,
#                 densort.experiments.size_beta), alpha_scale, beta_scale
#   moves         warmup_s (holding before the record), sequence of {q_deg, duration, hold}
#   bounds        a run is within the bounds if every move was done, no fault, every joint's
#                 peak |e| <= peak_error_deg and every joint settles to settle_band_deg within
#                 settling_s of each move's end (Fig. 7.5: peaks < 2.5 deg, settling < 2.5 s)
name: thesis
seed: 2018
scenarios: 1000
engine: engine/thesis.yaml
base_scenario: thesis
integrator: rk4_frozen_rigid_body
substeps: 1
uncertainty:
  mass_scale: {uniform: [0.7, 1.3]}
  friction_scale: {loguniform: [0.5, 2.0]}
  payload_mass: {uniform: [0.0, 3.0]}
  payload_com: [{uniform: [-0.05, 0.05]}, {uniform: [-0.05, 0.05]}, {uniform: [0.0, 0.1]}]
  delay_cycles: {choice: [0, 1]}
  encoder_noise_counts: {uniform: [0.0, 2.0]}
controllers:
  - {name: ctpid, controller: ctpid, gains: gains/thesis.yaml}
  - {name: vs_thesis, controller: ctpid_vs, gains: gains/thesis.yaml, boundary_layer: 0.2, beta: sized}
  - {name: vs_certified, controller: ctpid_vs, gains: gains/certified.yaml}
  # from `densort sweep tune thesis --scenarios 100 --candidates 16` (docs/sweeps.md), certificate verified
  - {name: vs_tuned, controller: ctpid_vs, gains: gains/tuned_thesis.yaml}
  # from `densort sweep tune thesis --space thesis_tune` (docs/sweeps.md): beta, PID per joint, certificate verified
  - {name: vs_tuned_joint, controller: ctpid_vs, gains: gains/tuned_thesis_per_joint.yaml}
moves:
  warmup_s: 2.0
  sequence:
    - {q_deg: [45, 45, 135, 45, 45, 45], duration: 2.0, hold: 3.0}
    - {q_deg: [0, 0, 90, 0, 0, 0], duration: 2.0, hold: 3.0}
bounds:
  peak_error_deg: 2.5
  settling_s: 2.5
  settle_band_deg: 0.1
