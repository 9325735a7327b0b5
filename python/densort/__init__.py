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

The package is layered (docs/architecture.md, "Modules"): ``densort.model``,
``densort.control``, ``densort.sim``, ``densort.link``, ``densort.design``,
``densort.ident``, ``densort.nn``, ``densort.study``, ``densort.viz`` and
``densort.cli``, each importing only the ones before it. Every error densort
raises on purpose is a ``densort.DensortError`` (densort.errors). Optional parts are
imported lazily so ``import densort`` stays light: ``densort.design.lmi``
(cvxpy), ``densort.viz.plots`` (matplotlib), ``densort.Client`` (lcm).
"""

from __future__ import annotations

from . import _core as _core
from ._core import Dynamics, JointDrive, Kinematics, RigidBody, RobotModel
from ._version import __version__
from .control.reasons import Reason, State
from .errors import ConfigError, DensortError
from .model import data_path, load_robot, planar2, vp6242, vp6242_public_dh, vp6242_thesis_dh

__all__ = [
    "Client",
    "ConfigError",
    "DensortError",
    "Dynamics",
    "Engine",
    "EngineClient",
    "EngineTimeout",
    "JointDrive",
    "Kinematics",
    "LcmUnavailable",
    "Reason",
    "Refused",
    "RigidBody",
    "RobotModel",
    "State",
    "__version__",
    "data_path",
    "load_robot",
    "planar2",
    "vp6242",
    "vp6242_public_dh",
    "vp6242_thesis_dh",
]


def __getattr__(name):
    # the LCM client loads lcm only when asked for: ``densort.Client``
    if name in ("Client", "EngineClient", "Refused", "EngineTimeout", "LcmUnavailable"):
        from .link import client

        return getattr(client, name)
    if name == "Engine":  # the engine in-process
        from .sim.engine import Engine

        return Engine
    if name == "reasons":  # imported by ``import densort`` before the layers; the shim warns
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'densort' has no attribute {name!r}")
