"""The robot model's loaders and the shipped robots (docs/model.md).

Every loader returns a ``RobotModel`` (data only, like Pinocchio's Model); the
algorithms run on its workspace ``Dynamics(model)``. Shipped robots returned a
``Dynamics`` in the first releases; the dynamics methods and ``.model`` still work
on the RobotModel they return now, with a DeprecationWarning (bind_model.cpp)."""

from __future__ import annotations

from densort import _core
from densort._core import RobotModel
from densort.model.data import data_path

__all__ = ["load_robot", "planar2", "vp6242", "vp6242_public_dh", "vp6242_thesis_dh"]


def load_robot(robot_file, drive_file=None, base_link: str = "base_link", tip_link: str = "flange") -> RobotModel:
    """Load a URDF or standard-DH YAML model plus its drive file.

    Raises ValueError naming the file and the field on any bad input."""
    return _core.load_robot(str(robot_file), "" if drive_file is None else str(drive_file), base_link, tip_link)


def vp6242() -> RobotModel:
    """The VP6242 (URDF geometry, estimated inertias, Table 6.1 drives; docs/model.md)."""
    return load_robot(data_path("vp6242.urdf"), data_path("vp6242_drive.yaml"))


def vp6242_thesis_dh() -> RobotModel:
    """The dissertation's App. A standard-DH model (toolbox joint variables)."""
    return load_robot(data_path("vp6242_thesis_dh.yaml"))


def vp6242_public_dh() -> RobotModel:
    """The public geometry as standard DH; q_DH = (q1, -q2, -q3, q4, -q5, q6)."""
    return load_robot(data_path("vp6242_public_dh.yaml"))


def planar2() -> RobotModel:
    """The planar two-joint arm of the dissertation's worked example (§2.3)."""
    return load_robot(data_path("planar2.yaml"))
