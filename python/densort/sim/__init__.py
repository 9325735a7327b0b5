"""The simulation layer: the engine in-process (densort.Engine), scenario files, the
lock-step simulation of the dissertation's runs and the tracking metrics of a log
(docs/architecture.md "Modules"). It imports only the control and model layers and
the foundation."""

from __future__ import annotations

from densort.sim.engine import Engine
from densort.sim.lockstep import simulate
from densort.sim.scenarios import scenario_path
from densort.sim.tracking import metrics, settling_per_move

__all__ = ["Engine", "metrics", "scenario_path", "settling_per_move", "simulate"]
