# densort-engine config: the thesis scenario over the RC7M current-command
# stream drive (docs/rc7m.md). The RC7M side — a real one behind a stream
# server, or densort-rc7m-emu with this same file — is the clock.
scenario: scenarios/thesis.yaml      # the controller's model (and the emulator's plant)
gains: gains/certified.yaml          # the certified VS law (docs/lmi.md); gains/thesis.yaml: §7.2 as printed
controller: ctpid_vs                 # ct | ctpid | ctpid_vs | nn_vs
start_q_deg: [0, 0, 90, 0, 0, 0]     # the emulator's start pose (a real robot is where it is)
blend_time: 0.2
hold_time: 0.5
position_margin_deg: 2.0
# Following-error limit (fault 27), engine default 10 deg: raised for this scenario, whose
# controller model is 15-20 % wrong on purpose (CT + PID lags by up to 28.7 deg; thesis.yaml).
following_error_deg: 45
drive:
  type: stream
  transport: udp                     # udp | tcp
  host: 127.0.0.1
  port: 5010
  max_misses: 10                     # consecutive cycles without a fresh state -> DRIVE_LINK_LOST (26)
  connect_timeout_s: 5.0
  # servo_kp: [0, 0, 0, 0, 0, 0]     # the RC7M's own servo PID [A/rad]: 0, as the manufacturer advises
