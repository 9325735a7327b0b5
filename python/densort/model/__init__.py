"""The robot model layer: the shipped data files, the model loaders and robots, and the
kinematic chain read from a URDF (docs/model.md, docs/architecture.md "Modules").

It imports only the foundation (``densort._core``, ``densort.errors``)."""

from __future__ import annotations

from densort._core import Dynamics, JointDrive, RigidBody, RobotModel
from densort.model.data import data_path
from densort.model.robots import load_robot, planar2, vp6242, vp6242_public_dh, vp6242_thesis_dh

__all__ = [
    "Dynamics",
    "JointDrive",
    "RigidBody",
    "RobotModel",
    "data_path",
    "load_robot",
    "planar2",
    "vp6242",
    "vp6242_public_dh",
    "vp6242_thesis_dh",
]
