# Denso VP6242, public geometry as a standard-DH table (docs/model.md): a3 = -0.075,
# d4 = 0.210, base 0.155 lower than the dissertation's (d1 = 0.280). It reproduces
# vp6242.urdf exactly when q_DH = (q1, -q2, -q3, q4, -q5, q6) (q native).
# Inertial parameters: densort's ESTIMATES (cylinders; docs/model.md, "Estimated parameters"), in DH link frames.
name: vp6242_public_dh
convention: standard_dh
gravity: [0, 0, -9.81]
links:
  - {name: link1, d: 0.28, a: 0, alpha: 1.5707963267948966, offset: 0,  # alpha pi/2
     mass: 3.0, com: [0, -0.05, 0], inertia: [0.00660625, 0.00660625, 0.0054, 0, 0, 0]}
  - {name: link2, d: 0, a: 0.21, alpha: 0, offset: 1.5707963267948966,  # alpha 0
     mass: 2.5, com: [-0.105, 0, 0], inertia: [0.010453125, 0.010453125, 0.00253125, 0, 0, 0]}
  - {name: link3, d: 0, a: -0.075, alpha: -1.5707963267948966, offset: -1.5707963267948966,  # alpha -pi/2
     mass: 1.8, com: [0.03, 0, 0.02], inertia: [0.00241125, 0.00241125, 0.0018225, 0, 0, 0]}
  - {name: link4, d: 0.21, a: 0, alpha: 1.5707963267948966, offset: 0,  # alpha pi/2
     mass: 1.2, com: [0, -0.09, 0], inertia: [0.0047775, 0.0047775, 0.000735, 0, 0, 0]}
  - {name: link5, d: 0, a: 0, alpha: -1.5707963267948966, offset: 0,  # alpha -pi/2
     mass: 0.6, com: [0, 0, 0.02], inertia: [0.00038, 0.00038, 0.00027, 0, 0, 0]}
  - {name: link6, d: 0.07, a: 0, alpha: 0, offset: 0,  # alpha 0
     mass: 0.1, com: [0, 0, -0.01], inertia: [1.3333e-05, 1.3333e-05, 2e-05, 0, 0, 0]}
drive:  # Table 6.1 + the estimates of vp6242_drive.yaml
  joints:
    - {name: joint1, gear_ratio: 120, encoder_counts_per_deg: 43690.66667, torque_constant: 0.38,
       rotor_inertia: 3e-06, viscous_friction: 2.0, coulomb_friction: 2.0,
       position_limits_deg: [-160, 160], velocity_limit_deg_s: 250, acceleration_limit_deg_s2: 1250, current_limit: 1.5}
    - {name: joint2, gear_ratio: 160, encoder_counts_per_deg: 58254.22222, torque_constant: 0.38,
       rotor_inertia: 3e-06, viscous_friction: 2.0, coulomb_friction: 2.0,
       position_limits_deg: [-120, 120], velocity_limit_deg_s: 187.5, acceleration_limit_deg_s2: 940, current_limit: 1.5}
    - {name: joint3, gear_ratio: 120, encoder_counts_per_deg: 43690.66667, torque_constant: 0.22,
       rotor_inertia: 3e-06, viscous_friction: 2.0, coulomb_friction: 2.0,
       position_limits_deg: [-160, -20], velocity_limit_deg_s: 250, acceleration_limit_deg_s2: 1250, current_limit: 2.0}
    - {name: joint4, gear_ratio: 100, encoder_counts_per_deg: 36408.88889, torque_constant: 0.21,
       rotor_inertia: 1e-06, viscous_friction: 0.2, coulomb_friction: 0.3,
       position_limits_deg: [-160, 160], velocity_limit_deg_s: 300, acceleration_limit_deg_s2: 1500, current_limit: 0.8}
    - {name: joint5, gear_ratio: 100, encoder_counts_per_deg: 36408.88889, torque_constant: 0.21,
       rotor_inertia: 1e-06, viscous_friction: 0.2, coulomb_friction: 0.3,
       position_limits_deg: [-120, 120], velocity_limit_deg_s: 300, acceleration_limit_deg_s2: 1500, current_limit: 0.8}
    - {name: joint6, gear_ratio: 100, encoder_counts_per_deg: 36408.88889, torque_constant: 0.21,
       rotor_inertia: 1e-06, viscous_friction: 0.2, coulomb_friction: 0.3,
       position_limits_deg: [-360, 360], velocity_limit_deg_s: 420, acceleration_limit_deg_s2: 2100, current_limit: 0.8}
