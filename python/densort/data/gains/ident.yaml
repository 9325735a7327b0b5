# Gains for identification runs (docs/identification.md): CT + PID (3.5) stiff
# enough to keep the arm on a fast excitation. Kp = 900, Kv = 60 give a
# critically damped error (omega_n = 30 rad/s); Ki = 900 removes the a-priori
# model's gravity and friction error (Routh (3.21): kp kv = 54000 > ki > 0).
# The dissertation's gains (thesis.yaml: Kp = Kv = 80) have a slow pole at
# Kp / Kv = 1 rad/s, and lag a 0.5 Hz excitation by tens of degrees.
pid:
  kp: 900
  kv: 60
  ki: 900
vs:
  F: [1.73, 2.05, 0.90]
  alpha: [64, 64, 64, 16, 16, 8]
  beta: [2, 20, 20, 2, 6.67, 4]
  boundary_layer: 0.1
