# `densort experiment thesis-exact`: the dissertation's experiments as it ran them,
# one run per data figure of chapters 3 and 7 (docs/experiments.md, "As the
# dissertation ran them"). Every setting of every run is a field here; a run's
# fields override `defaults`. Paths resolve against the data folder.
#
#   scenario              plant + controller model (data/scenarios)
#   controller            ct (3.1) | ctpid (3.5) | ctpid_vs (§7.2) | nn_vs (§7.3)
#   gains                 PID, F, alpha, beta, delta, injection (gains/thesis.yaml: as printed)
#   beta                  printed | sized (the measured torque-error bound x 1.2, never below the printed)
#   boundary_layer        delta of sgn(x) ~ x / (|x| + delta); App. E: 1e-13
#   half_step_prediction  false: the textbook sampled laws (3.1), (3.5)
#   warmup_s              the controller holds the start this long before the record
#   start_deg, step_deg   start pose (native) and the move of every joint [deg]
#   t_move, move_s, hold_s, record_s   the figure's timeline [s]: the move starts at
#                         t_move, lasts move_s, holds hold_s, returns; the record ends at record_s
#   open_loop             §3.2: {ref0_deg, initial_error_deg, move_s}, from t = 0, no warm-up
#   network               NN + VS's weight file
defaults:
  scenario: thesis_dh              # App. A's DH kinematics in the controller (scenarios/thesis_dh.yaml)
  gains: gains/thesis.yaml
  beta: printed                    # [2, 20, 20, 2, 6.67, 4] N m (§7.2, App. E)
  boundary_layer: 1.0e-13          # App. E
  half_step_prediction: false
  warmup_s: 5.0
  start_deg: [0, 0, 90, 0, 0, 0]
  step_deg: 45.0
  network: nn/thesis_lm.json       # the dissertation's nets on its sweep, Levenberg-Marquardt (docs/nn.md)
# Settling band: the dissertation states none. The textbooks it cites for its control
# theory (Nise 2011, Ogata 2010, Dorf and Bishop 2011) define the settling time by the
# 2 % criterion: 2 % of the 45 deg step.
settle_band_deg: 0.9
runs:
  fig3_open_loop:                  # Figs. 3.3-3.5 (§3.2): the dissertation's own simulation
    figures: ["3.3", "3.4", "3.5"]
    controller: ct
    scenario: thesis_dh_exact      # App. A as plant and model, toolbox angles, no joint limits
    open_loop: {ref0_deg: [0, 0, 0, -90, 0, -90], initial_error_deg: 1.0, move_s: 10.0}
  fig3_open_loop_no_error:         # §3.2's premise: theta(0) = theta_d(0) (no figure)
    figures: []
    controller: ct
    scenario: thesis_dh_exact
    open_loop: {ref0_deg: [0, 0, 0, -90, 0, -90], initial_error_deg: 0.0, move_s: 10.0}
  fig7_2:                          # §7.1: set point from 5 s to 40 s; 45 deg in 2 s, hold ~11 s, back in 2 s
    figures: ["7.2"]
    controller: ctpid
    t_move: 5.0
    move_s: 2.0
    hold_s: 11.0
    record_s: 40.0
  fig7_3:                          # §7.1: from 7 s to 80 s; 45 deg in 10 s, hold ~25 s, back in 10 s
    figures: ["7.3"]
    controller: ctpid
    t_move: 7.0
    move_s: 10.0
    hold_s: 25.0
    record_s: 80.0
  fig7_5:                          # §7.2: from 5 s to 30 s; up 9-11 s, hold to 19 s, back 19-21 s
    figures: ["7.5"]
    controller: ctpid_vs
    t_move: 9.0
    move_s: 2.0
    hold_s: 8.0
    record_s: 30.0
  fig7_6:                          # §7.2: from 7 s to 60 s; up 11-21 s, hold ~20 s, back 41-51 s
    figures: ["7.6"]
    controller: ctpid_vs
    t_move: 11.0
    move_s: 10.0
    hold_s: 20.0
    record_s: 60.0
  fig7_14:                         # §7.3.2: from 5 s to 30 s; up 12-14 s, hold to 23 s, back 23-25 s
    figures: ["7.14"]
    controller: nn_vs
    t_move: 12.0
    move_s: 2.0
    hold_s: 9.0
    record_s: 30.0
  fig7_15:                         # §7.3.2: from 7 s to 60 s; up 10-20 s, hold ~15 s, back 35-45 s
    figures: ["7.15"]
    controller: nn_vs
    t_move: 10.0
    move_s: 10.0
    hold_s: 15.0
    record_s: 60.0
# Figs. 7.7-7.12 (§7.3.1): the nets, their training data (the sweep, nn.collect_sweep)
# and their fit. Both training methods are reported; `defaults.network` runs NN + VS.
networks:
  gd: nn/thesis_gd.json            # plain gradient descent at 0.005 / 0.001, 40 000 epochs (traingd)
  lm: nn/thesis_lm.json            # Levenberg-Marquardt, 200 epochs (trainlm)
  reported_R: [0.9899, 0.9990]     # §7.3.1, nets 1 and 2
  figures_from: lm
