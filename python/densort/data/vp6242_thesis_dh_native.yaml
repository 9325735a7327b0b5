# Denso VP6242 as the dissertation modelled it (App. A, standard DH), in densort's
# NATIVE joint angles: App. A's joint variables (the toolbox's) are
# q_toolbox = (q1, -q2, -q3, q4, -q5, q6) native (the map of vp6242_public_dh.yaml, docs/model.md;
# App. A's limits confirm it: its J3 in [-160, -38] deg is native [38, 160] deg), so
# joints 2, 3 and 5 turn the other way (direction: -1, theta = offset - q).
# Kinematics as printed (a3 = -0.088, d4 = 0.197: the flange 18.4 mm off the public
# geometry); the inertial parameters are densort's estimates, as in
# vp6242_thesis_dh.yaml (App. A leaves them symbolic). No drive section: the scenario
# gives the native drive file (vp6242_drive.yaml).
# Used as the CONTROLLER's model of the thesis-exact runs (scenarios/thesis_dh.yaml),
# where the dissertation's controller used App. A through the Robotics Toolbox (§7).
name: vp6242_thesis_dh_native
convention: standard_dh
gravity: [0, 0, -9.81]
links:
  - {name: link1, d: 0.125, a: 0, alpha: 1.5707963267948966, direction: 1, offset: 0,  # alpha pi/2
     mass: 3.0, com: [0, -0.05, 0], inertia: [0.00660625, 0.00660625, 0.0054, 0, 0, 0]}
  - {name: link2, d: 0, a: 0.21, alpha: 0, direction: -1, offset: 1.5707963267948966,  # alpha 0
     mass: 2.5, com: [-0.105, 0, 0], inertia: [0.010453125, 0.010453125, 0.00253125, 0, 0, 0]}
  - {name: link3, d: 0, a: -0.088, alpha: -1.5707963267948966, direction: -1, offset: -1.5707963267948966,  # alpha -pi/2
     mass: 1.8, com: [0.03, 0, 0.02], inertia: [0.00241125, 0.00241125, 0.0018225, 0, 0, 0]}
  - {name: link4, d: 0.197, a: 0, alpha: 1.5707963267948966, direction: 1, offset: 0,  # alpha pi/2
     mass: 1.2, com: [0, -0.09, 0], inertia: [0.0047775, 0.0047775, 0.000735, 0, 0, 0]}
  - {name: link5, d: 0, a: 0, alpha: -1.5707963267948966, direction: -1, offset: 0,  # alpha -pi/2
     mass: 0.6, com: [0, 0, 0.02], inertia: [0.00038, 0.00038, 0.00027, 0, 0, 0]}
  - {name: link6, d: 0.07, a: 0, alpha: 0, direction: 1, offset: 0,  # alpha 0
     mass: 0.1, com: [0, 0, -0.01], inertia: [1.3333e-05, 1.3333e-05, 2e-05, 0, 0, 0]}
