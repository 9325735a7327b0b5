"""Foxglove's well-known message schemas, as JSON Schema (docs/dashboard.md).

Foxglove recognises a message by its schema *name* (``foxglove.FrameTransforms``,
``foxglove.JointStates``, ``foxglove.Log``, ...) and then reads its fields by
Foxglove's definitions: the 3D panel takes poses from FrameTransforms, the Log
panel lists Log messages, JointStates positions the joints. ``densort convert``
writes them in MCAP's ``jsonschema`` encoding, so the JSON schema of each must
be Foxglove's definition in Foxglove's JSON conventions:

- ``google.protobuf.Timestamp`` is ``{"sec", "nsec"}`` (``title: time``), Duration the same
  (``title: duration``); nsec within 0..999 999 999;
- an enum is its integer value (``oneOf`` of its ``const`` values, each titled by its name);
- ``bytes`` is a base64 string; 64-bit integers are JSON integers; a repeated field an array;
- a nested message an object titled by its full name (``foxglove.Vector3``).

The definitions are not written here: :func:`derive` reads them from the
protobuf descriptors that the foxglove-sdk package ships (its
``foxglove.messages.NAME.get_schema()``, a FileDescriptorSet) and maps them by
those rules. The results are shipped in ``data/foxglove/NAME.json`` (so a
conversion needs neither foxglove-sdk nor protobuf) and written by

    python -m densort.link.foxglove_schemas        # needs densort[view,test]

A test derives them again from the installed foxglove-sdk and compares, and
validates every converted message against them.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Dict

from densort.errors import ConfigError

DATA = Path(__file__).resolve().parents[1] / "data" / "foxglove"
NAMES = ("FrameTransforms", "JointStates", "Log")  # the ones densort writes

_TIME = {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}
_WELL_KNOWN = {
    ".google.protobuf.Timestamp": {"type": "object", "title": "time", "properties": _TIME},
    ".google.protobuf.Duration": {
        "type": "object",
        "title": "duration",
        "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}},
    },
}


def load(name: str) -> dict:
    """The shipped JSON schema of ``foxglove.NAME``."""
    return json.loads((DATA / f"{name}.json").read_text())


def derive(name: str) -> dict:
    """``foxglove.NAME``'s JSON schema from foxglove-sdk's protobuf descriptor."""
    import foxglove.messages
    from google.protobuf import descriptor_pb2

    fds = descriptor_pb2.FileDescriptorSet.FromString(getattr(foxglove.messages, name).get_schema().data)
    messages: Dict[str, object] = {}
    enums: Dict[str, object] = {}

    def collect(prefix, msg_types, enum_types):
        for e in enum_types:
            enums[f"{prefix}.{e.name}"] = e
        for m in msg_types:
            messages[f"{prefix}.{m.name}"] = m
            collect(f"{prefix}.{m.name}", m.nested_type, m.enum_type)

    for f in fds.file:
        collect("." + f.package, f.message_type, f.enum_type)
    return _message(messages, enums, f".foxglove.{name}")


def _message(messages, enums, full: str) -> dict:
    m = messages[full]
    return {"title": full[1:], "type": "object", "properties": {f.name: _field(messages, enums, f) for f in m.field}}


def _field(messages, enums, f) -> dict:
    from google.protobuf.descriptor_pb2 import FieldDescriptorProto as F

    t = f.type
    if t == F.TYPE_MESSAGE:
        one = dict(_WELL_KNOWN[f.type_name]) if f.type_name in _WELL_KNOWN else _message(messages, enums, f.type_name)
    elif t == F.TYPE_ENUM:
        e = enums[f.type_name]
        one = {"title": f.type_name[1:], "oneOf": [{"title": v.name, "const": v.number} for v in e.value]}
    elif t in (F.TYPE_DOUBLE, F.TYPE_FLOAT):
        one = {"type": "number"}
    elif t in (F.TYPE_UINT32, F.TYPE_UINT64, F.TYPE_FIXED32, F.TYPE_FIXED64):
        one = {"type": "integer", "minimum": 0}
    elif t in (F.TYPE_INT32, F.TYPE_INT64, F.TYPE_SINT32, F.TYPE_SINT64, F.TYPE_SFIXED32, F.TYPE_SFIXED64):
        one = {"type": "integer"}
    elif t == F.TYPE_BOOL:
        one = {"type": "boolean"}
    elif t == F.TYPE_STRING:
        one = {"type": "string"}
    elif t == F.TYPE_BYTES:
        one = {"type": "string", "contentEncoding": "base64"}
    else:
        raise ConfigError(f"{f.name}: protobuf field type {t} has no Foxglove JSON form")
    return {"type": "array", "items": one} if f.label == F.LABEL_REPEATED else one


def main() -> int:
    DATA.mkdir(parents=True, exist_ok=True)
    for n in NAMES:
        (DATA / f"{n}.json").write_text(json.dumps(derive(n), indent=1) + "\n")
        print(f"wrote {DATA / n}.json", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
