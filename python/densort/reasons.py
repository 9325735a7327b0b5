"""Reason codes and state names shared with the engine.

The codes are defined once, in C++ (``densort/supervisor.hpp``); this module
reads them from the bound library, so the two cannot disagree.
"""
from . import _core

REASON_NAMES = {code: name for code, name, _ in _core.reason_table()}
REASONS = {code: text for code, _, text in _core.reason_table()}
CODES = {name: code for code, name in REASON_NAMES.items()}
STATES = {1: "HOLDING", 2: "TRACKING", 3: "PAUSED", 4: "FAULT", 5: "ESTOP"}
# every registered control law (densort/registry.hpp): name -> id
CONTROLLER_TABLE = _core.controller_table()
CONTROLLERS = {name: cid for cid, name, _, _, _ in CONTROLLER_TABLE}
DRIVES = {1: "sim", 2: "stream", 3: "bcap"}
CONTROLLER_NAMES = {v: k for k, v in CONTROLLERS.items()}
COMMANDS = {"select_controller": 1, "hold": 2, "resume": 3, "estop": 4, "reset": 5}


def reason(code: int) -> str:
    return REASONS.get(int(code), f"unknown reason {code}")
