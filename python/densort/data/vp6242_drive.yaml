# Denso VP6242 drive trains, one entry per joint (dissertation Table 6.1; docs/model.md).
#
# Measured / published (Table 6.1): gear_ratio, encoder_counts_per_deg,
#   torque_constant (motor side, N m / A), position_limits_deg (native ranges).
# ESTIMATES (no public data; replace with identified values, no recompilation):
#   rotor_inertia (motor side, kg m^2; reflected as Jm G^2), viscous_friction
#   (joint side, N m s / rad), coulomb_friction (joint side, N m),
#   velocity_limit_deg_s (close to the catalogue maximum speeds),
#   acceleration_limit_deg_s2 (the reference's limit: the velocity limit reached in 0.2 s;
#   the drives could give 10-80x more, docs/engine.md "Motion limits"),
#   current_limit (A, motor peak current the controller allows).
# Torque from current: tau = gear_ratio * torque_constant * current.
joints:
  - {name: joint1, gear_ratio: 120, encoder_counts_per_deg: 43690.66667, torque_constant: 0.38,
     rotor_inertia: 3.0e-6, viscous_friction: 2.0, coulomb_friction: 2.0,
     position_limits_deg: [-160, 160], velocity_limit_deg_s: 250, acceleration_limit_deg_s2: 1250,
     current_limit: 1.5}
  - {name: joint2, gear_ratio: 160, encoder_counts_per_deg: 58254.22222, torque_constant: 0.38,
     rotor_inertia: 3.0e-6, viscous_friction: 2.0, coulomb_friction: 2.0,
     position_limits_deg: [-120, 120], velocity_limit_deg_s: 187.5, acceleration_limit_deg_s2: 940,
     current_limit: 1.5}
  - {name: joint3, gear_ratio: 120, encoder_counts_per_deg: 43690.66667, torque_constant: 0.22,
     rotor_inertia: 3.0e-6, viscous_friction: 2.0, coulomb_friction: 2.0,
     position_limits_deg: [20, 160], velocity_limit_deg_s: 250, acceleration_limit_deg_s2: 1250,
     current_limit: 2.0}
  - {name: joint4, gear_ratio: 100, encoder_counts_per_deg: 36408.88889, torque_constant: 0.21,
     rotor_inertia: 1.0e-6, viscous_friction: 0.2, coulomb_friction: 0.3,
     position_limits_deg: [-160, 160], velocity_limit_deg_s: 300, acceleration_limit_deg_s2: 1500,
     current_limit: 0.8}
  - {name: joint5, gear_ratio: 100, encoder_counts_per_deg: 36408.88889, torque_constant: 0.21,
     rotor_inertia: 1.0e-6, viscous_friction: 0.2, coulomb_friction: 0.3,
     position_limits_deg: [-120, 120], velocity_limit_deg_s: 300, acceleration_limit_deg_s2: 1500,
     current_limit: 0.8}
  - {name: joint6, gear_ratio: 100, encoder_counts_per_deg: 36408.88889, torque_constant: 0.21,
     rotor_inertia: 1.0e-6, viscous_friction: 0.2, coulomb_friction: 0.3,
     position_limits_deg: [-360, 360], velocity_limit_deg_s: 420, acceleration_limit_deg_s2: 2100,
     current_limit: 0.8}
