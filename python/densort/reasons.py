"""Reason codes and state names shared with the engine (cpp/include/densort/supervisor.hpp)."""

REASONS = {
    0: "none",
    1: "undecodable message (wrong fingerprint, truncated or malformed)",
    2: "message longer than its type (oversized)",
    3: "NaN or inf in a field",
    4: "target outside the joint limits",
    5: "duration not in (0, 3600] s",
    6: "unknown or unavailable controller",
    7: "unknown command",
    8: "gains fail validation",
    9: "not allowed in the current state",
    10: "command queue full",
    11: "wrong joint count",
    12: "network file refused",
    13: "controller not available on this drive (torque law on b-CAP, or position on a torque drive)",
    20: "joint limit exceeded",
    21: "velocity limit exceeded",
    22: "non-finite state or torque",
    23: "drive fault",
    24: "e-stop",
    25: "stopped by signal",
    26: "drive link lost",
}
STATES = {1: "HOLDING", 2: "TRACKING", 3: "PAUSED", 4: "FAULT", 5: "ESTOP"}
CONTROLLERS = {"ct": 1, "ctpid": 2, "ctpid_vs": 3, "nn_vs": 4, "position": 5}
DRIVES = {1: "sim", 2: "stream", 3: "bcap"}
CONTROLLER_NAMES = {v: k for k, v in CONTROLLERS.items()}
COMMANDS = {"select_controller": 1, "hold": 2, "resume": 3, "estop": 4, "reset": 5}


def reason(code: int) -> str:
    return REASONS.get(int(code), f"unknown reason {code}")
