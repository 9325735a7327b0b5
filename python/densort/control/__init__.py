"""The control layer: the laws (the bound registry), the supervisor's states and reason
codes, the shipped gains, and the dissertation's set-point schedules
(docs/architecture.md "Modules"). It imports only the model layer and the foundation."""

from __future__ import annotations

from densort.control.laws import CONTROLLER_NAMES, CONTROLLER_TABLE, CONTROLLERS, KINDS
from densort.control.reasons import Reason, Refused, State

__all__ = ["CONTROLLERS", "CONTROLLER_NAMES", "CONTROLLER_TABLE", "KINDS", "Reason", "Refused", "State"]
