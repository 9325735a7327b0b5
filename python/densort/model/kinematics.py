"""The arm's kinematic chain read from its URDF, for viewers (the dashboard's 3D
view, Foxglove's 3D panel): joint origins, axes and the link poses they give.

    chain = densort.arm_view.load_chain()          # densort/data/vp6242.urdf
    T = chain.link_poses(q)                        # {link: 4x4 pose in base_link}
    chain.flange(q)                                # == densort.vp6242().forward_kinematics(q)

URDF convention (ROS REP 103, the urdf XML format): a joint's transform from its
parent link to its child link is

    T = Trans(xyz) · Rz(yaw) · Ry(pitch) · Rx(roll) · Rot(axis, q)

for a revolute joint of angle q (a fixed joint has no Rot term). This is the
same chain KDL builds from the same file for the engine's dynamics; the viewers
use this small reader so that a page needs no kinematics library.

The shipped URDF has inertial estimates only, no <visual> elements:
:func:`viewer_urdf` adds a cylinder per link from its frame to the next
joint's origin (radius from the estimates in the file's comments, else 3 cm),
so Foxglove draws the arm, not only its frames.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from densort.errors import ConfigError


@dataclass
class Joint:
    name: str
    type: str  # revolute | continuous | prismatic | fixed
    parent: str
    child: str
    xyz: np.ndarray  # origin translation [m]
    rpy: np.ndarray  # origin roll, pitch, yaw [rad]
    axis: np.ndarray  # unit axis in the child frame
    lower: float = -math.inf
    upper: float = math.inf

    @property
    def moves(self) -> bool:
        return self.type in ("revolute", "continuous", "prismatic")

    def origin(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = rpy_matrix(self.rpy)
        T[:3, 3] = self.xyz
        return T

    def transform(self, q: float = 0.0) -> np.ndarray:
        """Parent link -> child link at joint value q [rad or m]."""
        T = self.origin()
        if self.type in ("revolute", "continuous"):
            R = np.eye(4)
            R[:3, :3] = axis_angle(self.axis, q)
            T = T @ R
        elif self.type == "prismatic":
            P = np.eye(4)
            P[:3, 3] = self.axis * q
            T = T @ P
        return T


def rpy_matrix(rpy) -> np.ndarray:
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def axis_angle(axis, angle: float) -> np.ndarray:
    """Rodrigues' formula: rotation by `angle` about the unit `axis`."""
    k = np.asarray(axis, float)
    k = k / np.linalg.norm(k)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def quaternion(R: np.ndarray) -> List[float]:
    """Unit quaternion [x, y, z, w] of a rotation matrix (Shepperd's method)."""
    m = np.asarray(R, float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    return [x, y, z, w]


def _vec(text: Optional[str], default) -> np.ndarray:
    if text is None:
        return np.array(default, float)
    v = np.array([float(t) for t in text.split()], float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ConfigError(f"expected 3 finite numbers, got '{text}'")
    return v


@dataclass
class Chain:
    """The serial chain from `base` to `tip` of a URDF (joints in order)."""

    name: str
    base: str
    tip: str
    joints: List[Joint]
    radii: Dict[str, float] = field(default_factory=dict)  # link -> drawing radius [m]
    urdf: str = ""

    @property
    def moving(self) -> List[Joint]:
        return [j for j in self.joints if j.moves]

    def link_poses(self, q: Sequence[float]) -> Dict[str, np.ndarray]:
        """Pose of every link of the chain in the base frame, for joint values q."""
        q = list(q)
        if len(q) != len(self.moving):
            raise ConfigError(f"expected {len(self.moving)} joint values, got {len(q)}")
        T = np.eye(4)
        poses = {self.base: T.copy()}
        i = 0
        for j in self.joints:
            if j.moves:
                T = T @ j.transform(q[i])
                i += 1
            else:
                T = T @ j.transform()
            poses[j.child] = T.copy()
        return poses

    def flange(self, q) -> np.ndarray:
        return self.link_poses(q)[self.tip]

    def as_json(self) -> dict:
        """What a page needs to draw the arm: the chain's joints (origin, axis, limits)."""
        return {
            "name": self.name,
            "base": self.base,
            "tip": self.tip,
            "joints": [
                {
                    "name": j.name,
                    "type": j.type,
                    "parent": j.parent,
                    "child": j.child,
                    "xyz": j.xyz.tolist(),
                    "rpy": j.rpy.tolist(),
                    "axis": j.axis.tolist(),
                    "lower": j.lower if math.isfinite(j.lower) else None,
                    "upper": j.upper if math.isfinite(j.upper) else None,
                    "radius": self.radii.get(j.parent, 0.03),
                }
                for j in self.joints
            ],
        }


def load_chain(path=None, base: str = "base_link", tip: str = "flange") -> Chain:
    """Read the chain base -> tip of a URDF file (default: the VP6242's).
    Raises ValueError naming the file and what is wrong."""
    if path is None:
        from densort.model.data import data_path

        path = data_path("vp6242.urdf")
    path = Path(path)
    text = path.read_text()
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise ConfigError(f"{path}: not valid XML: {e}") from None
    if root.tag != "robot":
        raise ConfigError(f"{path}: not a URDF (root element <{root.tag}>, expected <robot>)")
    by_child: Dict[str, Joint] = {}
    for el in root.findall("joint"):
        try:
            o = el.find("origin")
            a = el.find("axis")
            lim = el.find("limit")
            j = Joint(
                name=el.get("name", "?"),
                type=el.get("type", "fixed"),
                parent=el.find("parent").get("link"),
                child=el.find("child").get("link"),
                xyz=_vec(o.get("xyz") if o is not None else None, [0, 0, 0]),
                rpy=_vec(o.get("rpy") if o is not None else None, [0, 0, 0]),
                axis=_vec(a.get("xyz") if a is not None else None, [1, 0, 0]),
            )
            if lim is not None and j.type == "revolute":
                j.lower, j.upper = float(lim.get("lower", "-inf")), float(lim.get("upper", "inf"))
        except (AttributeError, ValueError) as e:
            raise ConfigError(f"{path}: joint '{el.get('name', '?')}': {e}") from None
        if j.moves and np.linalg.norm(j.axis) == 0:
            raise ConfigError(f"{path}: joint '{j.name}': zero axis")
        if j.moves:
            j.axis = j.axis / np.linalg.norm(j.axis)
        by_child[j.child] = j
    joints = []
    link = tip
    while link != base:
        if link not in by_child:
            raise ConfigError(f"{path}: no joint chain from '{base}' to '{tip}' (link '{link}' has no parent joint)")
        joints.append(by_child[link])
        link = by_child[link].parent
        if len(joints) > len(by_child):
            raise ConfigError(f"{path}: the joints form a loop")
    joints.reverse()
    # drawing radii: the estimates the file's comments state ("link1 ... r=0.06 m"), else 3 cm
    radii = {}
    for m in re.finditer(r'<link name="([^"]+)">\s*<!--[^>]*?r=([0-9.]+) m', text):
        radii[m.group(1)] = float(m.group(2))
    return Chain(name=root.get("name", path.stem), base=base, tip=tip, joints=joints, radii=radii, urdf=text)


def viewer_urdf(chain: Optional[Chain] = None) -> str:
    """The chain's URDF with a <visual> cylinder per link, from the link's frame
    to the origin of the next joint (what Foxglove's 3D panel draws)."""
    chain = chain or load_chain()
    root = ET.fromstring(chain.urdf)
    links = {el.get("name"): el for el in root.findall("link")}
    for j in chain.joints:
        el = links.get(j.parent)
        if el is None or el.find("visual") is not None:
            continue
        d = j.xyz
        length = float(np.linalg.norm(d))
        if length < 1e-6:
            continue
        z = d / length  # cylinder axis: +z of the visual frame onto d
        v = np.cross([0.0, 0.0, 1.0], z)
        s, c = float(np.linalg.norm(v)), float(z[2])
        R = np.eye(3) if s < 1e-12 else axis_angle(v / s, math.atan2(s, c))
        if s < 1e-12 and c < 0:
            R = axis_angle([1.0, 0.0, 0.0], math.pi)
        roll = math.atan2(R[2, 1], R[2, 2])
        pitch = math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2]))
        yaw = math.atan2(R[1, 0], R[0, 0])
        vis = ET.SubElement(el, "visual")
        ET.SubElement(vis, "origin", xyz=" ".join(f"{x:.6g}" for x in d / 2), rpy=f"{roll:.6g} {pitch:.6g} {yaw:.6g}")
        geom = ET.SubElement(vis, "geometry")
        ET.SubElement(geom, "cylinder", radius=f"{chain.radii.get(j.parent, 0.03):.4g}", length=f"{length:.6g}")
        mat = ET.SubElement(vis, "material", name="densort_grey")
        ET.SubElement(mat, "color", rgba="0.75 0.75 0.78 1")
    return ET.tostring(root, encoding="unicode")
