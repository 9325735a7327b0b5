"""Reason codes and state names shared with the engine.

The codes are defined once, in C++ (``densort/supervisor.hpp``); this module
reads them from the bound library, so the two cannot disagree. ``State`` and
``Reason`` are ``enum.IntEnum`` types made by the bindings from those tables
(``State.FAULT == 4``, ``Reason(27).name == "FOLLOWING_ERROR"``); the dicts
below are the same codes by name, as the client and the CLI use them. The law
table is densort.control.laws' (imported here too, where the client and the CLI
have always found it).

:class:`Refused` is the one error for a request the engine refused, raised alike by
the in-process engine (densort.Engine) and the LCM client (densort.Client).
"""

from __future__ import annotations

from densort import _core
from densort.control.laws import CONTROLLER_NAMES, CONTROLLER_TABLE, CONTROLLERS
from densort.errors import DensortError

__all__ = [
    "CODES",
    "COMMANDS",
    "CONTROLLERS",
    "CONTROLLER_NAMES",
    "CONTROLLER_TABLE",
    "DRIVES",
    "REASONS",
    "REASON_NAMES",
    "STATES",
    "Reason",
    "Refused",
    "State",
    "reason",
]

State = _core.SupervisorState
Reason = _core.Reason

REASON_NAMES = {code: name for code, name, _ in _core.reason_table()}
REASONS = {code: text for code, _, text in _core.reason_table()}
CODES = {name: code for code, name in REASON_NAMES.items()}
STATES = {code: name for code, name in _core.state_table()}
DRIVES = {1: "sim", 2: "stream", 3: "bcap"}
COMMANDS = {"select_controller": 1, "hold": 2, "resume": 3, "estop": 4, "reset": 5}


def reason(code: int) -> str:
    return REASONS.get(int(code), f"unknown reason {code}")


class Refused(DensortError, RuntimeError):
    """The engine refused a request; ``code`` is its reason code (densort.control.reasons)."""

    def __init__(self, what: str, code: int, authenticated: bool = True):
        hint = ""
        if code == CODES["unauthenticated"]:
            hint = " (the engine's key differs from this client's: see `densort key show` on the engine's host)"
        elif code == CODES["not_lease_holder"] or code == CODES["lease_busy"]:
            hint = " (another client holds the command lease; status.lease_holder names it)"
        super().__init__(
            f"{what} refused by the engine: {reason(code)} (code {code}){hint}"
            + ("" if authenticated else " [reply not verified]")
        )
        self.code = code
