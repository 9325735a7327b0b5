"""Read lcm-logger files into numpy arrays, per channel and field.

    log = densort.logs.read_log("run.lcmlog")
    log["DENSORT_STATUS"]["q"]        # (messages, 6) array
    log["DENSORT_STATUS"]["log_utime"] # logger receive time [us]

Messages are decoded by their fingerprint with the densort types; other
channels are counted in ``log.skipped``. A truncated or corrupt file is read up
to the damage: everything before it is returned and ``log.errors`` says where
it stopped (``strict=True`` raises instead).
"""
from __future__ import annotations

import os
import struct
from collections import defaultdict
from typing import Dict, List

import numpy as np

_SYNC = 0xEDA1DA01


class Log(dict):
    """channel -> {field: array}; plus .skipped (channel -> count) and .errors."""

    def __init__(self):
        super().__init__()
        self.skipped: Dict[str, int] = {}
        self.errors: List[str] = []


def _type_table():
    from . import lcmtypes

    table = {}
    for name in ("status_t", "setpoint_t", "gains_t", "command_t", "timing_t", "network_t"):
        cls = getattr(lcmtypes, name)
        table[cls._get_packed_fingerprint()] = cls
    return table


def _fields(cls):
    return list(cls.__slots__)


def read_events(path):
    """Yield (utime, channel, data) from an lcm-logger file, checking every header.
    Raises ValueError at the first damaged event (after yielding all before it)."""
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        pos = 0
        while True:
            hdr = f.read(28)
            if not hdr:
                return
            if len(hdr) < 28:
                raise ValueError(f"{path}: truncated event header at byte {pos}")
            sync, _num, utime, clen, dlen = struct.unpack(">IqqII", hdr)
            if sync != _SYNC:
                raise ValueError(f"{path}: bad sync word at byte {pos} (not an LCM log, or corrupt)")
            if clen > 1024 or pos + 28 + clen + dlen > size:
                raise ValueError(f"{path}: event at byte {pos} runs past the end of the file (truncated)")
            channel = f.read(clen).decode("utf-8", "replace")
            data = f.read(dlen)
            yield utime, channel, data
            pos += 28 + clen + dlen


def read_log(path, strict: bool = False) -> Log:
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path}: no such log file")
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
            r = rows[channel]
            r["log_utime"].append(utime)
            for fld in _fields(cls):
                r[fld].append(getattr(msg, fld))
    except ValueError as e:
        if strict:
            raise
        log.errors.append(str(e))
    for channel, r in rows.items():
        log[channel] = {k: np.asarray(v) for k, v in r.items()}
    return log
