# Per-joint search space for `densort sweep tune thesis --space thesis_tune` (docs/sweeps.md).
# A coordinate search (densort.sweep_tune.search): each round takes one knob; every option
# is tried on each joint that still leaves the bounds somewhere, and each such joint keeps
# the option that keeps IT within the bounds most often (then the least chatter on it).
# Every candidate is designed and verified by the LMI (densort.lmi.design_arm, one (4.10)
# block per joint) and its beta checked against the robust bound before it runs.
#
# Fields:
#   start    the first incumbent: kp, kv, ki, alpha_scale, beta_scale (one number or 6),
#            boundary_layer (one number: the engine's delta)
#   rounds   [{knob, options}]: knob beta_scale | alpha_scale (factors >= 1 on the certified
#            file's beta / alpha: below them the certificate does not hold) | pid ([kp, kv, ki]
#            triples, Routh (3.21); F, P and alpha are designed for them) | boundary_layer
#            (the arm's delta, chosen on whole runs) | saturation (delta and every beta times
#            the same factor: each joint's gain inside the layer, beta_i / delta, is kept and the
#            torque where sgn_delta saturates, M_hat beta, moves; chosen on whole runs)
#   screen   scenarios per screen round (seed: the sweep's + 1)
#   screen_max  when the incumbent keeps every joint within the bounds on the screen, the
#            screen doubles, up to this many scenarios
#   confirm  scenarios for the finalists (seed: the sweep's + 2)
#   keep     finalists taken from the screen to the confirm step
start: {kp: 80, kv: 80, ki: 4, alpha_scale: 1, beta_scale: 2, boundary_layer: 0.2}
rounds:
  - {knob: beta_scale, options: [1.5, 2, 2.5, 3, 4, 6, 8]}
  - {knob: pid, options: [[80, 80, 4], [80, 80, 40], [80, 80, 400], [400, 40, 2000]]}
  - {knob: beta_scale, options: [2, 2.5, 3, 4, 5, 6, 8, 10]}
  - {knob: alpha_scale, options: [1, 2, 4]}
  - {knob: boundary_layer, options: [0.15, 0.2, 0.3]}
  # second pass: the wrist's failures left are settling just over 2.5 s with the VS torque at
  # M_hat beta (docs/sweeps.md): raise the saturation, keep the layer gains, then beta again
  - {knob: saturation, options: [1, 1.5, 2, 3]}
  - {knob: beta_scale, options: [2, 3, 4, 5, 6, 8, 10, 12]}
  - {knob: pid, options: [[80, 80, 4], [80, 80, 400], [400, 40, 2000]]}
  # third pass: faster surfaces (the LMI's F for stiffer PID gains: their poles -3.3 +- 4.6j to
  # -5.3 +- 4.9j, against -2.3 +- 4.1j for 400 / 40 / 2000) for what still settles late
  - {knob: pid, options: [[400, 40, 2000], [900, 60, 4500], [1600, 80, 8000], [2500, 100, 12500]]}
  - {knob: beta_scale, options: [1.5, 2, 2.5, 3, 4, 5, 6]}
screen: 100
screen_max: 400
confirm: 300
keep: 3
