"""densort — real-time control of the Denso VP6242, Python front end.

The dynamics, trajectories, controllers and plant are the C++ library
(``densort._core``, pybind11) that the 1 kHz engine runs. Units are SI and
radians everywhere; degrees only at user-facing edges.

The model type is ``RobotModel`` (data only, like Pinocchio's Model): every
loader returns one, ``load_robot`` and the shipped robots ``vp6242()``,
``vp6242_thesis_dh()``, ``vp6242_public_dh()``, ``planar2()``. The algorithms
run on its workspace ``Dynamics(model)`` (docs/model.md)::

    robot = densort.vp6242()          # print(robot): joints, frames, limits, masses
    dyn = densort.Dynamics(robot)
    tau = dyn.inverse_dynamics(q, qd, qdd)            # one state, shape (6,)
    TAU = dyn.inverse_dynamics_batch(Q, QD, QDD)      # N states, shape (N, 6)

Three ways to use it (README.md): the model (``densort.vp6242()``), the
engine in-process (``densort.Engine``), and the engine process driven over
LCM (``densort.Client``; ``EngineClient`` is the same class, its first name).

Optional parts are imported lazily so ``import densort`` stays light:
``densort.lmi`` (cvxpy), ``densort.plots`` (matplotlib), ``densort.Client`` (lcm).
"""

from __future__ import annotations

from importlib import metadata as _metadata
from importlib import resources as _resources
from pathlib import Path

from . import _core
from ._core import Dynamics, JointDrive, RigidBody, RobotModel
from .reasons import Reason, State

__all__ = [
    "Dynamics",
    "JointDrive",
    "RigidBody",
    "RobotModel",
    "Reason",
    "State",
    "data_path",
    "load_robot",
    "vp6242",
    "vp6242_thesis_dh",
    "vp6242_public_dh",
    "planar2",
    "Client",
    "EngineClient",
    "Refused",
    "EngineTimeout",
    "LcmUnavailable",
    "Engine",
]
# the installed distribution's version: pyproject.toml's, the one source (CMake reads it too)
__version__ = _metadata.version("densort")


def data_path(name: str = "") -> Path:
    """Path of a file shipped in ``densort/data`` (URDF, drive and scenario files)."""
    return Path(str(_resources.files("densort") / "data")) / name


def load_robot(robot_file, drive_file=None, base_link: str = "base_link", tip_link: str = "flange") -> RobotModel:
    """Load a URDF or standard-DH YAML model plus its drive file.

    Raises ValueError naming the file and the field on any bad input."""
    return _core.load_robot(str(robot_file), "" if drive_file is None else str(drive_file), base_link, tip_link)


# The shipped robots. Before issue 13 these returned a Dynamics; the
# dynamics methods and ``.model`` still work on the RobotModel they return
# now, with a DeprecationWarning (bind_model.cpp).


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


def __getattr__(name):
    # the LCM client loads lcm only when asked for: ``densort.Client``
    if name in ("Client", "EngineClient", "Refused", "EngineTimeout", "LcmUnavailable"):
        from . import client

        return getattr(client, name)
    if name == "Engine":  # the engine in-process
        from .engine import Engine

        return Engine
    raise AttributeError(f"module 'densort' has no attribute {name!r}")
