# densort-engine config: b-CAP slave mode (position streaming) on an RC7M
# (docs/rc7m.md). The engine sends the quintic reference q_d each cycle; the
# controller's own servo tracks it. Torque controllers are refused on this drive.
scenario: scenarios/thesis.yaml      # limits, and the emulator's plant
controller: position
start_q_deg: [0, 0, 90, 0, 0, 0]     # the emulator's start pose (a real robot is where it is)
hold_time: 0.5
position_margin_deg: 2.0
drive:
  type: bcap
  transport: udp                     # the public RC7M driver streamed over UDP
  host: 127.0.0.1
  port: 5007
  controller: rc7m                   # rc7m | rc8: the call sequence, provider and formats (docs/rc7m.md)
  mode: 0x102                        # joint, slave mode 1 ("RC7 async"): one slot, holds on a missed cycle
  float32: true                      # RC7M: slvMove arrays as R4 (J1..J6 [deg], 0); false: R8. RC8: always R8 x 8
  period_ms: 1                       # the slave cycle: 1 (RC7M); 8 (RC8: one target per 8 engine cycles)
  max_misses: 10                     # consecutive slave cycles without a reply -> DRIVE_LINK_LOST (26)
  # current_readback: true           # RC8: slvRecvFormat 0x0040 (motor currents) -> status.current_meas
  # time_stamp: true                 # RC8: slvRecvFormat 0x0010 (its time stamp, us) -> status.drive_stamp_us
  # current_scale: 1.0               # [A] per unit of the RC8's current value (its unit is not public: check it)
