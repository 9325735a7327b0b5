# Drive trains for App. A's DH table (vp6242_thesis_dh.yaml) in the dissertation's
# own simulation of open-loop computed torque (§3.2, Figs. 3.2-3.5): the Robotics
# Toolbox integrates the arm without joint limits, and that run starts outside App. A's
# own J3 range ([-160, -38] deg: the start is 1 deg), so no hard stops here: every
# position limit is +-360 deg. Everything else as in vp6242_thesis_dh.yaml (Table 6.1
# and densort's estimates).
joints:
  - {name: joint1, gear_ratio: 120, encoder_counts_per_deg: 43690.66667, torque_constant: 0.38,
     rotor_inertia: 3e-06, viscous_friction: 2.0, coulomb_friction: 2.0,
     position_limits_deg: [-360, 360], velocity_limit_deg_s: 250, acceleration_limit_deg_s2: 1250, current_limit: 1.5}
  - {name: joint2, gear_ratio: 160, encoder_counts_per_deg: 58254.22222, torque_constant: 0.38,
     rotor_inertia: 3e-06, viscous_friction: 2.0, coulomb_friction: 2.0,
     position_limits_deg: [-360, 360], velocity_limit_deg_s: 187.5, acceleration_limit_deg_s2: 940, current_limit: 1.5}
  - {name: joint3, gear_ratio: 120, encoder_counts_per_deg: 43690.66667, torque_constant: 0.22,
     rotor_inertia: 3e-06, viscous_friction: 2.0, coulomb_friction: 2.0,
     position_limits_deg: [-360, 360], velocity_limit_deg_s: 250, acceleration_limit_deg_s2: 1250, current_limit: 2.0}
  - {name: joint4, gear_ratio: 100, encoder_counts_per_deg: 36408.88889, torque_constant: 0.21,
     rotor_inertia: 1e-06, viscous_friction: 0.2, coulomb_friction: 0.3,
     position_limits_deg: [-360, 360], velocity_limit_deg_s: 300, acceleration_limit_deg_s2: 1500, current_limit: 0.8}
  - {name: joint5, gear_ratio: 100, encoder_counts_per_deg: 36408.88889, torque_constant: 0.21,
     rotor_inertia: 1e-06, viscous_friction: 0.2, coulomb_friction: 0.3,
     position_limits_deg: [-360, 360], velocity_limit_deg_s: 300, acceleration_limit_deg_s2: 1500, current_limit: 0.8}
  - {name: joint6, gear_ratio: 100, encoder_counts_per_deg: 36408.88889, torque_constant: 0.21,
     rotor_inertia: 1e-06, viscous_friction: 0.2, coulomb_friction: 0.3,
     position_limits_deg: [-360, 360], velocity_limit_deg_s: 420, acceleration_limit_deg_s2: 2100, current_limit: 0.8}
