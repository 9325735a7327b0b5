"""Reason codes and state names shared with the engine.

The codes are defined once, in C++ (``densort/supervisor.hpp``); this module
reads them from the bound library, so the two cannot disagree. ``State`` and
``Reason`` are ``enum.IntEnum`` types made by the bindings from those tables
(``State.FAULT == 4``, ``Reason(27).name == "FOLLOWING_ERROR"``); the dicts
below are the same codes by name, as the client and the CLI use them.
"""

from . import _core

State = _core.SupervisorState
Reason = _core.Reason

REASON_NAMES = {code: name for code, name, _ in _core.reason_table()}
REASONS = {code: text for code, _, text in _core.reason_table()}
CODES = {name: code for code, name in REASON_NAMES.items()}
STATES = {code: name for code, name in _core.state_table()}
# every registered control law (densort/registry.hpp): name -> id
CONTROLLER_TABLE = _core.controller_table()
CONTROLLERS = {name: cid for cid, name, _, _, _ in CONTROLLER_TABLE}
DRIVES = {1: "sim", 2: "stream", 3: "bcap"}
CONTROLLER_NAMES = {v: k for k, v in CONTROLLERS.items()}
COMMANDS = {"select_controller": 1, "hold": 2, "resume": 3, "estop": 4, "reset": 5}


def reason(code: int) -> str:
    return REASONS.get(int(code), f"unknown reason {code}")
