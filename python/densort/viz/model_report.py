"""A small text report of the robot models (the foundation's demo)."""

from __future__ import annotations

import numpy as np

from densort._core import Dynamics
from densort.model.robots import planar2, vp6242


def _fmt(v, prec=4) -> str:
    return "[" + ", ".join(f"{x:{prec + 6}.{prec}f}" for x in np.asarray(v).ravel()) + "]"


def model_report() -> str:
    out = []
    p2 = Dynamics(planar2())
    tau = p2.inverse_dynamics([np.pi / 2, 0], [1, 2], [3, 4])
    out.append("Worked example (dissertation §2.3, planar 2-joint arm)")
    out.append(
        f"  rne(q=[pi/2,0], qd=[1,2], qdd=[3,4]) = {_fmt(tau, 6)} N m"
        "   (dissertation: [0.779, 0.1974]; exact 0.777865, 0.197365)"
    )
    for q2 in (0.0, np.pi / 2):
        M = p2.mass_matrix([0, q2])
        out.append(
            f"  M(q2={q2:4.2f}) = [[{M[0, 0]:.6f}, {M[0, 1]:.6f}], [{M[1, 0]:.6f}, {M[1, 1]:.6f}]]"
            f"   eq. 2.14: M11 = {0.134695 + 0.063 * np.cos(q2):.6f}, M12 = {0.014695 + 0.0315 * np.cos(q2):.6f}"
        )
    m = vp6242()
    robot = Dynamics(m)
    out.append("")
    out.append(f"Denso VP6242 ({m.source})")
    out.append("  INERTIAL PARAMETERS ARE ESTIMATES (docs/model.md): cylinders, ~13 kg with the base")
    out.append(f"  link masses [kg]: {_fmt([l.mass for l in m.links], 2)}")
    out.append(f"  torque limits G Kt i_max [N m]: {_fmt(m.tau_max, 1)}")
    poses = {
        "start [0, 0, 90, 0, 0, 0] deg": [0, 0, 90, 0, 0, 0],
        "arm horizontal [0, 90, 0, 0, 0, 0] deg": [0, 90, 0, 0, 0, 0],
        "moved [45, 45, 135, 45, 45, 45] deg": [45, 45, 135, 45, 45, 45],
    }
    for name, qdeg in poses.items():
        q = np.radians(qdeg)
        g = robot.gravity(q)
        M = robot.mass_matrix(q)
        T = robot.forward_kinematics(q)
        out.append(f"  {name}")
        out.append(f"    gravity G(q) [N m]   = {_fmt(g, 3)}")
        out.append(f"    diag M(q) [kg m^2]   = {_fmt(np.diag(M), 4)}  (cond {np.linalg.cond(M):.0f})")
        out.append(f"    flange position [m]  = {_fmt(T[:3, 3], 4)}")
    return "\n".join(out)
