"""Engine logs and live status in the viewers robotics people use (docs/dashboard.md).

``densort convert LOG.lcmlog OUT.mcap`` writes an MCAP file (the ``mcap``
library) that Foxglove opens; the same messages go live through ``densort live
--foxglove`` (densort.live). Messages are JSON with a JSON Schema each
(MCAP's ``jsonschema`` schema encoding, ``json`` message encoding), so any
MCAP reader can decode them without densort:

| topic | schema | one per | what |
|---|---|---|---|
| /densort/joint_states | densort.JointStates | status (every cycle) | measured q, qd, reference, error, commanded and measured torque, currents (rad, rad/s, N m, A) |
| /densort/supervisor | densort.Supervisor | status | state, fault, refusals, controller, lease |
| /densort/drive | densort.DriveLink | status | the drive link's counters, fresh flag, round trip |
| /densort/timing | densort.LoopTiming | timing_t (2 Hz) | wake-up latency, compute time, overruns |
| /densort/events | densort.SupervisorEvent | state change or refusal | the supervisor's events as text |
| /joint_states | foxglove.JointStates | status | measured angle, velocity and commanded torque per joint (Foxglove's own schema) |
| /joint_states/reference | foxglove.JointStates | status | the reference: angle, velocity, acceleration |
| /densort/log | foxglove.Log | as /densort/events | the same events for Foxglove's Log panel (ERROR: FAULT, ESTOP; WARNING: refusals) |
| /tf | foxglove.FrameTransforms | every `tf_every`-th status (10: 100 Hz) | each URDF joint's transform, for the 3D panel |
| /robot_description | std_msgs/msg/String | once | the URDF with a cylinder per link (densort.arm_view.viewer_urdf) |

The ``foxglove.*`` schemas are Foxglove's well-known ones, derived from the
foxglove-sdk's own definitions (densort.foxglove_schemas, shipped as
data/foxglove/*.json); the ``densort.*`` ones carry everything status_t has.

The URDF is also attached to the file (``vp6242.urdf``), and a metadata
record ``densort`` names the source log and the versions.

Times: an MCAP message's log_time is the logger's receive time (the lcm-logger
event time), its publish_time and the message's ``timestamp`` the engine's
status.utime (wall clock, or cycle x 1 ms with the virtual clock), its
sequence the engine's cycle.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from densort.errors import ConfigError, MissingFileError


def _obj(props: dict, title: str, desc: str = "") -> dict:
    return {"title": title, "description": desc, "type": "object", "properties": props}


_TIME = {
    "type": "object",
    "title": "time",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}},
}
_NUMS = {"type": "array", "items": {"type": ["number", "null"]}}
_INT, _NUM, _BOOL, _STR = {"type": "integer"}, {"type": ["number", "null"]}, {"type": "boolean"}, {"type": "string"}

_FOXGLOVE = ("JointStates", "Log", "FrameTransforms")


def _foxglove(name: str) -> dict:
    from densort.link.foxglove_schemas import load

    return load(name)


SCHEMAS: Dict[str, dict] = {
    "densort.JointStates": _obj(
        {
            "timestamp": _TIME,
            "cycle": _INT,
            "name": {"type": "array", "items": _STR},
            "position": _NUMS,
            "velocity": _NUMS,
            "effort": _NUMS,
            "position_ref": _NUMS,
            "velocity_ref": _NUMS,
            "acceleration_ref": _NUMS,
            "target": _NUMS,
            "error": _NUMS,
            "sliding_variable": _NUMS,
            "current_cmd": _NUMS,
            "current_measured": _BOOL,
            "current_meas": _NUMS,
            "effort_meas": _NUMS,
        },
        "densort.JointStates",
        "densort-engine status_t, one per RT cycle: angles [rad], velocities [rad/s], "
        "torques (effort) [N m], currents [A]; error = position - position_ref",
    ),
    "densort.Supervisor": _obj(
        {
            "timestamp": _TIME,
            "cycle": _INT,
            "state": _INT,
            "state_name": _STR,
            "fault_code": _INT,
            "fault": _STR,
            "last_refusal": _INT,
            "refusal": _STR,
            "refusals": _INT,
            "accepted": _INT,
            "controller": _INT,
            "controller_name": _STR,
            "moving": _BOOL,
            "saturated": _BOOL,
            "blending": _BOOL,
            "move_duration": _NUM,
            "last_setpoint_seq": _INT,
            "last_command_seq": _INT,
            "lease_holder": _INT,
            "lease_left_ms": _NUM,
            "authenticated": _BOOL,
            "instance": _INT,
            "instance_text": _STR,
            "lease_holder_text": _STR,
        },
        "densort.Supervisor",
        "the engine's supervisor (docs/engine.md): states 1 HOLDING, 2 TRACKING, 3 PAUSED, "
        "4 FAULT, 5 ESTOP; reason codes as densort.reasons; instance_text and "
        "lease_holder_text: the 64-bit ids in decimal, exact where JSON numbers are doubles",
    ),
    "densort.DriveLink": _obj(
        {
            "timestamp": _TIME,
            "cycle": _INT,
            "drive": _STR,
            "fresh": _BOOL,
            "rtt_us": _NUM,
            "misses": _INT,
            "missed": _INT,
            "lost": _INT,
            "received": _INT,
            "rejected": _INT,
            "resends": _INT,
            "error": _INT,
            "slave_misses": _INT,
            "foreign": _INT,
        },
        "densort.DriveLink",
        "the drive link's counters (status_t drive_*), cumulative since the engine started",
    ),
    "densort.LoopTiming": _obj(
        {
            "timestamp": _TIME,
            "cycles": _INT,
            "overruns": _INT,
            "status_dropped": _INT,
            "wake_p50_us": _NUM,
            "wake_p99_us": _NUM,
            "wake_p999_us": _NUM,
            "wake_max_us": _NUM,
            "compute_p50_us": _NUM,
            "compute_p99_us": _NUM,
            "compute_max_us": _NUM,
            "realtime": _BOOL,
            "virtual_clock": _BOOL,
            "instance": _INT,
            "instance_text": _STR,
        },
        "densort.LoopTiming",
        "RT loop timing (timing_t, about 2 Hz): wake-up latency after the deadline and "
        "compute time [us], cumulative overruns",
    ),
    "densort.SupervisorEvent": _obj(
        {
            "timestamp": _TIME,
            "cycle": _INT,
            "kind": _STR,
            "state": _INT,
            "code": _INT,
            "count": _INT,
            "text": _STR,
        },
        "densort.SupervisorEvent",
        "a supervisor state change (kind 'state') or refused messages (kind 'refusal')",
    ),
    "std_msgs/msg/String": _obj({"data": _STR}, "std_msgs/msg/String"),
}
SCHEMAS.update({f"foxglove.{n}": _foxglove(n) for n in _FOXGLOVE})
TOPICS = {
    "/densort/joint_states": "densort.JointStates",
    "/densort/supervisor": "densort.Supervisor",
    "/densort/drive": "densort.DriveLink",
    "/densort/timing": "densort.LoopTiming",
    "/densort/events": "densort.SupervisorEvent",
    "/joint_states": "foxglove.JointStates",
    "/joint_states/reference": "foxglove.JointStates",
    "/densort/log": "foxglove.Log",
    "/tf": "foxglove.FrameTransforms",
    "/robot_description": "std_msgs/msg/String",
}
LOG_INFO, LOG_WARNING, LOG_ERROR = 2, 3, 4  # foxglove.Log.Level


def _t(utime_us: int) -> dict:
    u = int(utime_us)
    return {"sec": u // 1_000_000, "nsec": (u % 1_000_000) * 1000}


def _f(v) -> list:
    """Floats for JSON: NaN / inf (a fault, 22) become null."""
    return [float(x) if math.isfinite(x) else None for x in np.asarray(v, float).ravel()]


def _n(x) -> Optional[float]:
    x = float(x)
    return x if math.isfinite(x) else None


class StatusEncoder:
    """status_t / timing_t (LCM messages, or one row of a read_log() dict) ->
    the JSON messages above. Keeps the previous status to find events."""

    def __init__(self, chain=None, joint_names: Optional[List[str]] = None):
        from densort.model.kinematics import load_chain

        self.chain = chain or load_chain()
        self.names = joint_names or [j.name for j in self.chain.moving]
        self.prev_state = None
        self.prev_fault = 0
        self.prev_refusals = None

    def joint_states(self, s) -> dict:
        n = int(s.njoints)
        return {
            "timestamp": _t(s.utime),
            "cycle": int(s.cycle),
            "name": self.names[:n],
            "position": _f(s.q[:n]),
            "velocity": _f(s.qd[:n]),
            "effort": _f(s.tau_cmd[:n]),
            "position_ref": _f(s.q_ref[:n]),
            "velocity_ref": _f(s.qd_ref[:n]),
            "acceleration_ref": _f(s.qdd_ref[:n]),
            "target": _f(s.target[:n]),
            "error": _f(s.e[:n]),
            "sliding_variable": _f(s.Y[:n]),
            "current_cmd": _f(s.current_cmd[:n]),
            "current_measured": bool(s.current_measured),
            "current_meas": _f(s.current_meas[:n]),
            "effort_meas": _f(s.tau_meas[:n]),
        }

    def _joints(self, n: int, **fields) -> list:
        """foxglove.JointState per joint; a non-finite value (a fault, 22) is left out (the fields are optional)."""
        out = []
        for i in range(n):
            j = {"name": self.names[i]}
            for k, v in fields.items():
                x = float(v[i])
                if math.isfinite(x):
                    j[k] = x
            out.append(j)
        return out

    def foxglove_joint_states(self, s) -> dict:
        """foxglove.JointStates: measured angle [rad], velocity [rad/s], commanded torque (effort) [N m]."""
        n = int(s.njoints)
        return {"timestamp": _t(s.utime), "joints": self._joints(n, position=s.q, velocity=s.qd, effort=s.tau_cmd)}

    def foxglove_reference(self, s) -> dict:
        """foxglove.JointStates of the reference trajectory (the quintic's q_ref, qd_ref, qdd_ref)."""
        n = int(s.njoints)
        return {
            "timestamp": _t(s.utime),
            "joints": self._joints(n, position=s.q_ref, velocity=s.qd_ref, acceleration=s.qdd_ref),
        }

    @staticmethod
    def log(ev: dict) -> dict:
        """A supervisor event as foxglove.Log (Foxglove's Log panel)."""
        level = LOG_WARNING if ev["kind"] == "refusal" else LOG_ERROR if ev["state"] in (4, 5) else LOG_INFO
        return {
            "timestamp": ev["timestamp"],
            "level": level,
            "message": f"cycle {ev['cycle']}: {ev['text']}",
            "name": "densort-engine supervisor",
            "file": "",
            "line": 0,
        }

    def status_messages(self, s, with_tf: bool) -> List[tuple]:
        """Every (topic, message) one status gives, in the order written."""
        out = [
            ("/densort/joint_states", self.joint_states(s)),
            ("/densort/supervisor", self.supervisor(s)),
            ("/densort/drive", self.drive(s)),
            ("/joint_states", self.foxglove_joint_states(s)),
            ("/joint_states/reference", self.foxglove_reference(s)),
        ]
        for ev in self.events(s):
            out += [("/densort/events", ev), ("/densort/log", self.log(ev))]
        if with_tf:
            out.append(("/tf", self.transforms(s)))
        return out

    def supervisor(self, s) -> dict:
        from densort.control.reasons import CONTROLLER_NAMES, STATES, reason

        return {
            "timestamp": _t(s.utime),
            "cycle": int(s.cycle),
            "state": int(s.state),
            "state_name": STATES.get(int(s.state), str(s.state)),
            "fault_code": int(s.fault_code),
            "fault": reason(s.fault_code) if s.fault_code else "",
            "last_refusal": int(s.last_refusal),
            "refusal": reason(s.last_refusal) if s.last_refusal else "",
            "refusals": int(s.refusals),
            "accepted": int(s.accepted),
            "controller": int(s.controller),
            "controller_name": CONTROLLER_NAMES.get(int(s.controller), str(s.controller)),
            "moving": bool(s.moving),
            "saturated": bool(s.saturated),
            "blending": bool(s.blending),
            "move_duration": _n(s.move_duration),
            "last_setpoint_seq": int(s.last_setpoint_seq),
            "last_command_seq": int(s.last_command_seq),
            "lease_holder": int(s.lease_holder),
            "lease_left_ms": _n(s.lease_left_ms),
            "authenticated": bool(s.authenticated),
            "instance": int(s.instance),
            # JavaScript (Foxglove) reads JSON numbers as doubles: 53 bits. The ids are 64-bit
            # random numbers, so each also goes as its exact decimal text.
            "instance_text": str(int(s.instance)),
            "lease_holder_text": str(int(s.lease_holder)),
        }

    def drive(self, s) -> dict:
        from densort.control.reasons import DRIVES

        return {
            "timestamp": _t(s.utime),
            "cycle": int(s.cycle),
            "drive": DRIVES.get(int(s.drive), str(s.drive)),
            "fresh": bool(s.drive_fresh),
            "rtt_us": _n(s.drive_rtt_us),
            "misses": int(s.drive_misses),
            "missed": int(s.drive_missed),
            "lost": int(s.drive_lost),
            "received": int(s.drive_received),
            "rejected": int(s.drive_rejected),
            "resends": int(s.drive_resends),
            "error": int(s.drive_error) & 0xFFFFFFFF,
            "slave_misses": int(s.drive_slave_misses),
            "foreign": int(s.drive_foreign),
        }

    def events(self, s) -> List[dict]:
        """The supervisor events this status shows against the previous one."""
        from densort.control.reasons import STATES, reason

        out = []
        state, fault = int(s.state), int(s.fault_code)
        if state != self.prev_state or (fault != self.prev_fault and fault):
            text = STATES.get(state, str(state))
            if self.prev_state is not None:
                text = f"{STATES.get(self.prev_state, self.prev_state)} -> {text}"
            if fault:
                text += f": {reason(fault)} ({fault})"
            out.append(
                {
                    "timestamp": _t(s.utime),
                    "cycle": int(s.cycle),
                    "kind": "state",
                    "state": state,
                    "code": fault,
                    "count": 1,
                    "text": text,
                }
            )
            self.prev_state, self.prev_fault = state, fault
        if self.prev_refusals is not None and int(s.refusals) > self.prev_refusals:
            k = int(s.refusals) - self.prev_refusals
            out.append(
                {
                    "timestamp": _t(s.utime),
                    "cycle": int(s.cycle),
                    "kind": "refusal",
                    "state": state,
                    "code": int(s.last_refusal),
                    "count": k,
                    "text": f"refused {k} message{'s' if k > 1 else ''}: {reason(s.last_refusal)} "
                    f"({int(s.last_refusal)})",
                }
            )
        self.prev_refusals = int(s.refusals)
        return out

    def transforms(self, s) -> dict:
        """Each URDF joint's transform parent -> child at the measured angles."""
        ts = _t(s.utime)
        out, i = [], 0
        from densort.model.kinematics import quaternion

        q = list(s.q)
        for j in self.chain.joints:
            T = j.transform(q[i]) if j.moves else j.transform()
            i += j.moves
            x, y, z, w = quaternion(T[:3, :3])
            out.append(
                {
                    "timestamp": ts,
                    "parent_frame_id": j.parent,
                    "child_frame_id": j.child,
                    "translation": {"x": float(T[0, 3]), "y": float(T[1, 3]), "z": float(T[2, 3])},
                    "rotation": {"x": x, "y": y, "z": z, "w": w},
                }
            )
        return {"transforms": out}

    def timing(self, m) -> dict:
        d = {
            f: getattr(m, f) for f in ("cycles", "overruns", "status_dropped", "realtime", "virtual_clock", "instance")
        }
        d.update(
            {
                f: _n(getattr(m, f))
                for f in (
                    "wake_p50_us",
                    "wake_p99_us",
                    "wake_p999_us",
                    "wake_max_us",
                    "compute_p50_us",
                    "compute_p99_us",
                    "compute_max_us",
                )
            }
        )
        d = {k: (int(v) if isinstance(v, (int, np.integer)) and not isinstance(v, bool) else v) for k, v in d.items()}
        d["realtime"], d["virtual_clock"] = bool(m.realtime), bool(m.virtual_clock)
        d["timestamp"] = _t(m.utime)
        d["instance_text"] = str(int(m.instance))
        return d


def _dump(d: dict) -> bytes:
    return json.dumps(d, separators=(",", ":"), allow_nan=False).encode()


def convert(log_path, out_path, tf_every: int = 10, compression: str = "zstd") -> Dict[str, int]:
    """Convert an lcm-logger file to MCAP; returns the message count per topic.

    Messages are read with LCM's reader (densort.logs.read_events) and decoded by
    fingerprint; other channels are skipped and a broken tail is reported
    (a warning, and everything before it is written, as densort plot does)."""
    from mcap.writer import CompressionType, Writer

    from densort._version import __version__
    from densort.link.logs import _type_table, read_events
    from densort.model.kinematics import viewer_urdf

    if tf_every < 1:
        raise ConfigError(f"tf_every = {tf_every}: expected at least 1")
    log_path, out_path = Path(log_path), Path(out_path)
    if not log_path.exists():
        raise MissingFileError(f"{log_path}: no such log file")
    table = _type_table()
    enc = StatusEncoder()
    counts = {t: 0 for t in TOPICS}
    tail_error = None
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
    tmp = out_path.with_name(out_path.name + ".part")
    with open(tmp, "wb") as f:
        w = Writer(f, compression=comp)
        w.start(profile="", library=f"densort {__version__}")
        sid = {name: w.register_schema(name=name, encoding="jsonschema", data=_dump(s)) for name, s in SCHEMAS.items()}
        cid = {
            topic: w.register_channel(topic=topic, message_encoding="json", schema_id=sid[name])
            for topic, name in TOPICS.items()
        }
        urdf = viewer_urdf(enc.chain)
        w.add_attachment(
            create_time=0, log_time=0, name="vp6242.urdf", media_type="application/xml", data=urdf.encode()
        )
        first = True
        n_status = 0
        skipped: Dict[str, int] = {}

        def put(topic, log_ns, pub_ns, seq, d):
            w.add_message(
                channel_id=cid[topic], log_time=log_ns, publish_time=pub_ns, sequence=seq & 0xFFFFFFFF, data=_dump(d)
            )
            counts[topic] += 1

        try:
            for utime, channel, data in read_events(log_path):
                cls = table.get(data[:8])
                name = getattr(cls, "__name__", "")
                if name not in ("status_t", "timing_t"):
                    skipped[channel] = skipped.get(channel, 0) + 1
                    continue
                try:
                    m = cls.decode(data)
                except Exception:
                    skipped[channel] = skipped.get(channel, 0) + 1
                    continue
                log_ns = int(utime) * 1000
                pub_ns = max(0, int(m.utime)) * 1000
                if first:
                    put("/robot_description", log_ns, pub_ns, 0, {"data": urdf})
                    first = False
                if name == "timing_t":
                    put("/densort/timing", log_ns, pub_ns, int(m.cycles), enc.timing(m))
                    continue
                if not (1 <= m.njoints <= 6):
                    skipped[channel] = skipped.get(channel, 0) + 1
                    continue
                cyc = int(m.cycle)
                for topic, d in enc.status_messages(m, with_tf=n_status % tf_every == 0):
                    put(topic, log_ns, pub_ns, cyc, d)
                n_status += 1
        except ValueError as e:
            if "not an LCM log" in str(e):
                w.finish()
                f.close()
                tmp.unlink()
                raise
            tail_error = str(e)
        w.add_metadata(
            "densort",
            {
                "source": str(log_path),
                "densort": __version__,
                "status_messages": str(n_status),
                "tf_every": str(tf_every),
                "skipped": json.dumps(skipped),
                "tail_error": tail_error or "",
            },
        )
        w.finish()
    tmp.replace(out_path)
    if n_status == 0 and counts["/densort/timing"] == 0:
        raise ConfigError(
            f"{log_path}: no densort status or timing messages (channels seen: "
            f"{', '.join(sorted(skipped)) or 'none'}); wrote an empty {out_path}"
        )
    if tail_error:  # as densort plot: say where the file broke, keep what is there
        print(f"densort convert: warning: {tail_error}; {out_path} holds everything before it", file=sys.stderr)
    return counts
