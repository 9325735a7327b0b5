"""Read lcm-logger files into numpy arrays, per channel and field.

    log = densort.logs.read_log("run.lcmlog")
    log["DENSORT_STATUS"]["q"]        # (messages, 6) array
    log["DENSORT_STATUS"]["log_utime"] # logger receive time [us]

Events are read with LCM's own reader (``lcm.EventLog``); messages are decoded
by their fingerprint with the densort types; other channels are counted in
``log.skipped``. A truncated or corrupt file is read up to the damage:
everything before it is returned and ``log.errors`` says how many events were
read and at which byte the file breaks (``strict=True`` raises instead). A file
that is not an LCM log raises ValueError saying so. A status whose njoints is
not 1..6 is skipped with an error.
"""

from __future__ import annotations

import os
import struct
from collections import defaultdict
from typing import Dict, List

import numpy as np

from densort.errors import ConfigError, MissingFileError

_SYNC = 0xEDA1DA01


class Log(dict):
    """channel -> {field: array}; plus .skipped (channel -> count) and .errors."""

    def __init__(self):
        super().__init__()
        self.skipped: Dict[str, int] = {}
        self.errors: List[str] = []


def _type_table():
    from densort import lcmtypes

    table = {}
    for name in ("status_t", "setpoint_t", "gains_t", "command_t", "timing_t", "network_t", "reply_t"):
        cls = getattr(lcmtypes, name)
        table[cls._get_packed_fingerprint()] = cls
    return table


def _fields(cls):
    return list(cls.__slots__)


def read_events(path):
    """Yield (utime, channel, data) from an lcm-logger file (lcm.EventLog), then
    check that the events account for every byte: raises ValueError naming how
    many events were read and the byte where the file breaks (truncated or
    corrupt), or that it is not an LCM log at all."""
    import lcm

    path = os.fspath(path)
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        head = f.read(4)
    if size and (len(head) < 4 or struct.unpack(">I", head.ljust(4, b"\0"))[0] != _SYNC):
        raise ConfigError(f"{path}: not an LCM log (no LCM event sync word 0x{_SYNC:08X} at byte 0)")
    log = lcm.EventLog(path, "r")
    pos, n = 0, 0
    try:
        for ev in log:
            channel = ev.channel if isinstance(ev.channel, str) else ev.channel.decode("utf-8", "replace")
            pos += 28 + len(channel.encode()) + len(ev.data)
            n += 1
            yield ev.timestamp, channel, ev.data
    finally:
        log.close()
    if pos != size:
        raise ConfigError(
            f"{path}: the log breaks at byte {pos} of {size} after {n} complete events "
            f"(truncated or corrupt; everything before it was read)"
        )


def read_log(path, strict: bool = False) -> Log:
    path = os.fspath(path)
    if not os.path.exists(path):
        raise MissingFileError(f"{path}: no such log file")
    if os.path.getsize(path) == 0:
        raise ConfigError(f"{path}: empty file (no LCM events)")
    table = _type_table()
    rows: Dict[str, Dict[str, list]] = defaultdict(lambda: defaultdict(list))
    log = Log()
    try:
        for utime, channel, data in read_events(path):
            cls = table.get(data[:8])
            if cls is None:
                log.skipped[channel] = log.skipped.get(channel, 0) + 1
                continue
            try:
                msg = cls.decode(data)
            except Exception as e:  # a message the right fingerprint but bad bytes
                log.errors.append(f"{path}: undecodable {channel} message at log time {utime}: {e}")
                continue
            if hasattr(msg, "njoints") and not (1 <= msg.njoints <= 6):
                log.errors.append(
                    f"{path}: {channel} message at log time {utime} has njoints = {msg.njoints} "
                    f"(expected 1..6): skipped"
                )
                continue
            r = rows[channel]
            r["log_utime"].append(utime)
            for fld in _fields(cls):
                r[fld].append(getattr(msg, fld))
    except ValueError as e:
        if strict or str(e).endswith("at byte 0)") or "empty file" in str(e):
            raise  # not a log at all: nothing to return
        log.errors.append(str(e))
    for channel, r in rows.items():
        log[channel] = {k: np.asarray(v) for k, v in r.items()}
    return log
