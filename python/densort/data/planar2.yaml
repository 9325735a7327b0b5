# Planar 2-joint arm of the dissertation's worked example (§2.3, Tables 2.1–2.2).
# Standard DH (Corke's SerialLink convention): link frame i at the end of link i.
# com: centre of mass in link frame i [m]; inertia about the COM [kg m^2] as
# [ixx, iyy, izz, ixy, ixz, iyz]. Gear 1:1, no friction, no rotor inertia.
# Check: rne(q=[pi/2, 0], qd=[1, 2], qdd=[3, 4]) = [0.777865, 0.197365] N m;
# M11 = 0.134695 + 0.063 cos q2, M12 = 0.014695 + 0.0315 cos q2, M22 = 0.014695 (2.14).
name: planar2
convention: standard_dh
gravity: [0, 0, -9.81]   # normal to the plane of motion: no gravity torque
links:
  - {name: link1, a: 0.30, d: 0, alpha: 0, offset: 0, mass: 1.0, com: [-0.15, 0, 0],
     inertia: [0, 0.0075, 0.0075, 0, 0, 0]}
  - {name: link2, a: 0.21, d: 0, alpha: 0, offset: 0, mass: 1.0, com: [-0.105, 0, 0],
     inertia: [0, 0.00367, 0.00367, 0, 0, 0]}
drive:
  joints:
    - {name: joint1, gear_ratio: 1, torque_constant: 1, position_limits_deg: [-160, 160]}
    - {name: joint2, gear_ratio: 1, torque_constant: 1, position_limits_deg: [-160, 160]}
