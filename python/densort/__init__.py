"""densort — real-time control of the Denso VP6242, Python front end.

The dynamics, trajectories, controllers and plant are the C++ library
(``densort._core``, pybind11) that the 1 kHz engine runs. Units are SI and
radians everywhere; degrees only at user-facing edges.

Optional parts are imported lazily so ``import densort`` stays light:
``densort.lmi`` (cvxpy), ``densort.plots`` (matplotlib).
"""
from __future__ import annotations

from importlib import resources as _resources
from pathlib import Path

from . import _core
from ._core import Dynamics, JointDrive, RigidBody, RobotModel

__all__ = [
    "Dynamics", "JointDrive", "RigidBody", "RobotModel",
    "data_path", "load_robot", "vp6242", "vp6242_thesis_dh", "vp6242_public_dh", "planar2",
    "Client", "Refused", "EngineTimeout", "Engine",
]
__version__ = "0.1.0"


def data_path(name: str = "") -> Path:
    """Path of a file shipped in ``densort/data`` (URDF, drive and scenario files)."""
    return Path(str(_resources.files("densort") / "data")) / name


def load_robot(robot_file, drive_file=None, base_link: str = "base_link", tip_link: str = "flange") -> RobotModel:
    """Load a URDF or standard-DH YAML model plus its drive file.

    Raises ValueError naming the file and the field on any bad input."""
    return _core.load_robot(str(robot_file), "" if drive_file is None else str(drive_file), base_link, tip_link)


def vp6242() -> Dynamics:
    """The VP6242 (URDF geometry, estimated inertias of SPEC §1, Table 6.1 drives)."""
    return Dynamics(load_robot(data_path("vp6242.urdf"), data_path("vp6242_drive.yaml")))


def vp6242_thesis_dh() -> Dynamics:
    """The dissertation's App. A standard-DH model (toolbox joint variables)."""
    return Dynamics(load_robot(data_path("vp6242_thesis_dh.yaml")))


def vp6242_public_dh() -> Dynamics:
    """The public geometry as standard DH; q_DH = (q1, -q2, -q3, q4, -q5, q6)."""
    return Dynamics(load_robot(data_path("vp6242_public_dh.yaml")))


def planar2() -> Dynamics:
    """The planar two-joint arm of the dissertation's worked example (§2.3)."""
    return Dynamics(load_robot(data_path("planar2.yaml")))


def __getattr__(name):
    # the LCM client loads lcm only when asked for: ``densort.Client``
    if name in ("Client", "Refused", "EngineTimeout"):
        from . import client

        return getattr(client, name)
    if name == "Engine":  # the engine in-process
        from .engine import Engine

        return Engine
    raise AttributeError(f"module 'densort' has no attribute {name!r}")
