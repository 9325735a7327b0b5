"""The control laws: the registry of the bound library (densort/registry.hpp), read once.

Every law's id, name and title come from C++ (``_core.controller_table()``), so the
engine, the client, the CLI and the simulations cannot disagree on them. A law's id
is its ``_core.ControllerKind`` value."""

from __future__ import annotations

from densort import _core

__all__ = ["CONTROLLERS", "CONTROLLER_NAMES", "CONTROLLER_TABLE", "KINDS", "NETWORK", "SIMULATED"]

# every registered control law (densort/registry.hpp): (id, name, title, interface, needs a network)
CONTROLLER_TABLE = _core.controller_table()
CONTROLLERS = {name: cid for cid, name, _, _, _ in CONTROLLER_TABLE}  # name -> id
CONTROLLER_NAMES = {v: k for k, v in CONTROLLERS.items()}  # id -> name

# the laws of the dissertation that the lock-step simulation (_core.Simulation) runs
SIMULATED = ("ct", "ctpid", "ctpid_vs", "nn_vs")
KINDS = {name: _core.ControllerKind(CONTROLLERS[name]) for name in SIMULATED}  # name -> ControllerKind

NETWORK = "nn/general.json"  # the shipped default network (data/nn, docs/nn.md), trained by `densort nn train`
