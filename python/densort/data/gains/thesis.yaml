# The dissertation's gains. PID of §7.1 (3.5): Ki = 4, Kp = 80, Kv = 80 on every
# joint (Routh (3.21): ki > 0 and kp*kv > ki holds). VS of §7.2: F = (1.73,
# 2.05, 0.90) per joint (7.1), alpha (7.2), beta = the measured torque-error
# bound on the hardware [N m], boundary layer delta of sgn(x) ~ x/(|x|+delta).
pid:
  kp: 80
  kv: 80
  ki: 4
vs:
  F: [1.73, 2.05, 0.90]
  alpha: [64, 64, 64, 16, 16, 8]
  beta: [2, 20, 20, 2, 6.67, 4]
  boundary_layer: 1.0e-13
