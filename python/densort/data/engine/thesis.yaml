# densort-engine config: the thesis scenario on the in-process simulated plant.
# Paths resolve against this file's folder, then its parent (here: the data folder). A copy elsewhere
# needs absolute paths, or `densort.data_path("scenarios/thesis.yaml")` written in.
scenario: scenarios/thesis.yaml      # plant + controller model (dissertation §7, docs/experiments.md)
gains: gains/certified.yaml          # PID (3.5) and the certified VS law (docs/lmi.md); gains/thesis.yaml: the §7.2 law as printed
controller: ctpid                    # ct | ctpid | ctpid_vs  (switch at run time over LCM)
model_point: actual                  # actual (default) | desired (Fig. 3.7)
half_step_prediction: true           # laws 1-4 evaluate the model half a period ahead; false: the textbook laws (3.1), (3.5)
start_q_deg: [0, 0, 90, 0, 0, 0]     # the plant's initial pose (native angles)
blend_time: 0.2                      # bumpless controller / gains switch: fade time [s]
hold_time: 0.5                       # HOLD command: stop within this time [s]
position_margin_deg: 2.0             # supervisor: fault beyond the joint limits + this (at most 10)
# Following-error limit: fault 27 when |q - q_ref| exceeds it on a joint (one number, or one
# per joint). The engine's default is 10 deg. This scenario's controller model is 15-20 %
# wrong on purpose (dissertation §7), and CT + PID then lags by up to 28.7 deg on joint 5-6
# (docs/experiments.md), so it is raised here; keep 10 or less for a well-identified model.
following_error_deg: 45
# schedule:                          # optional fixed-time setpoints (deterministic runs)
#   - {t: 1.0, q_deg: [45, 45, 135, 45, 45, 45], duration: 2.0}
