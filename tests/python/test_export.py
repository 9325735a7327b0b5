"""Engine logs in the common viewers. A real engine's log (virtual
clock, a schedule, a refused message, an ESTOP) converted to MCAP and read back
with the mcap reader; the HTML run report; the live Foxglove stream."""

import base64
import json
import math
import re
import textwrap
import time
from typing import ClassVar

import numpy as np
import pytest

import densort
from densort.link.logs import read_log
from engine_procs import URL, Procs, need_netns


@pytest.fixture(scope="module")
def engine_log(tmp_path_factory):
    """A 2.5 s virtual-clock run into lcm-logger: two moves, a garbage command
    (refused), an ESTOP at the end (the state changes and a fault to convert)."""
    from densort.link.client import Client

    tmp = tmp_path_factory.mktemp("export")
    cfg = tmp / "run.yaml"
    d = densort.data_path
    cfg.write_text(
        textwrap.dedent(f"""
        scenario: {d("scenarios/thesis.yaml")}
        gains: {d("gains/certified.yaml")}
        controller: ctpid_vs
        start_q_deg: [0, 0, 90, 0, 0, 0]
        schedule:
          - {{t: 0.2, q_deg: [30, 20, 110, 10, 20, 30], duration: 0.6}}
          - {{t: 1.2, q_deg: [0, 0, 90, 0, 0, 0], duration: 0.6}}
    """)
    )
    procs = Procs()
    log_path = tmp / "run.lcmlog"
    try:
        logger = procs.logger(log_path)
        # 1000 cycles per wall second: the client below has time to act within the run
        eng = procs.engine(cfg, clock="virtual", duration=2.5, extra=["--max-rate", "1000"])
        with Client(URL, timeout=5.0) as c:
            c.wait_for(lambda s: s.cycle >= 1500, 5.0)
            c.publish_raw("DENSORT_COMMAND", b"\x00" * 7)  # undecodable: refused (1), counted in status
            c.wait_for(lambda s: s.refusals >= 1, 2.0)
            c.estop()
        assert eng.wait(30) == 0
        procs.stop_logger(logger)
    finally:
        procs.close()
    return log_path, cfg


def _mcap_messages(path):
    from mcap.reader import make_reader

    out = {}
    with open(path, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        for schema, channel, msg in r.iter_messages(log_time_order=False):  # as written: the log's order
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            out.setdefault(channel.topic, []).append((schema, msg))
    return out, summary


@pytest.mark.process
@need_netns
def test_a_converted_mcap_file_has_the_logs_messages_and_values(engine_log, tmp_path):
    from densort.link.export import SCHEMAS, convert

    log_path, _ = engine_log
    log = read_log(log_path)
    st, tm = log["DENSORT_STATUS"], log["DENSORT_TIMING"]
    n = len(st["cycle"])
    assert n > 500 and len(tm["cycles"]) >= 2  # (UDP to the logger may lose some: the log is the reference)
    out = tmp_path / "run.mcap"
    counts = convert(log_path, out)
    msgs, summary = _mcap_messages(out)
    # message counts: one per status on the status topics, one per timing_t, /tf for every 10th status
    assert len(msgs["/densort/joint_states"]) == len(msgs["/densort/supervisor"]) == len(msgs["/densort/drive"]) == n
    assert len(msgs["/densort/timing"]) == len(tm["cycles"])
    assert len(msgs["/tf"]) == math.ceil(n / 10)
    assert len(msgs["/robot_description"]) == 1
    assert counts == {t: len(v) for t, v in msgs.items()}
    # the supervisor's events, counted independently from the state and refusal columns
    changes = 1 + int(np.count_nonzero(np.diff(st["state"])))
    refusal_steps = int(np.count_nonzero(np.diff(st["refusals"]) > 0))
    ev = [json.loads(m.data) for _, m in msgs["/densort/events"]]
    assert len(ev) == changes + refusal_steps and refusal_steps >= 1
    last = [e for e in ev if e["kind"] == "state"][-1]
    assert last["text"].endswith("-> ESTOP: e-stop (24)") and last["code"] == 24 and last["state"] == 5
    assert any(e["kind"] == "refusal" and e["code"] == 1 for e in ev)
    # values, exactly (JSON carries doubles round-trip)
    js = [json.loads(m.data) for _, m in msgs["/densort/joint_states"]]
    np.testing.assert_array_equal([j["position"] for j in js], st["q"])
    np.testing.assert_array_equal([j["position_ref"] for j in js], st["q_ref"])
    np.testing.assert_array_equal([j["effort"] for j in js], st["tau_cmd"])
    np.testing.assert_array_equal([j["error"] for j in js], st["e"])
    np.testing.assert_array_equal([j["cycle"] for j in js], st["cycle"])
    sv = [json.loads(m.data) for _, m in msgs["/densort/supervisor"]]
    np.testing.assert_array_equal([s["state"] for s in sv], st["state"])
    np.testing.assert_array_equal([s["refusals"] for s in sv], st["refusals"])
    np.testing.assert_array_equal([s["fault_code"] for s in sv], st["fault_code"])
    # the 64-bit ids, also as exact text: what a JavaScript viewer (53-bit doubles) reads unrounded
    assert [int(s["instance_text"]) for s in sv] == [int(v) for v in st["instance"]]
    assert [int(s["lease_holder_text"]) for s in sv] == [int(v) for v in st["lease_holder"]]
    dr = [json.loads(m.data) for _, m in msgs["/densort/drive"]]
    np.testing.assert_array_equal([d["fresh"] for d in dr], st["drive_fresh"].astype(bool))
    tj = [json.loads(m.data) for _, m in msgs["/densort/timing"]]
    np.testing.assert_array_equal([t["wake_p99_us"] for t in tj], tm["wake_p99_us"])
    np.testing.assert_array_equal([t["overruns"] for t in tj], tm["overruns"])
    # times: log_time is the logger's, publish_time and timestamp the engine's
    raw = [m for _, m in msgs["/densort/joint_states"]]
    np.testing.assert_array_equal([m.log_time for m in raw], st["log_utime"] * 1000)
    np.testing.assert_array_equal([m.publish_time for m in raw], st["utime"] * 1000)
    assert all(j["timestamp"]["sec"] * 10**9 + j["timestamp"]["nsec"] == u * 1000 for j, u in zip(js, st["utime"]))
    # every message field is declared by its schema
    for topic, items in msgs.items():
        schema, m = items[-1]
        declared = set(json.loads(schema.data)["properties"])
        assert set(json.loads(m.data)) <= declared, topic
        assert json.loads(schema.data) == SCHEMAS[schema.name]
    # /tf: the flange pose composed from the transforms == the engine model's (KDL) at the measured angles
    robot = densort.vp6242()
    for k in (0, len(msgs["/tf"]) // 2, len(msgs["/tf"]) - 1):
        tfs = json.loads(msgs["/tf"][k][1].data)["transforms"]
        T = np.eye(4)
        for t in tfs:
            x, y, z, w = (t["rotation"][c] for c in "xyzw")
            R = np.array(
                [
                    [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
                ]
            )
            A = np.eye(4)
            A[:3, :3], A[:3, 3] = R, [t["translation"][c] for c in "xyz"]
            T = T @ A
        assert tfs[0]["parent_frame_id"] == "base_link" and tfs[-1]["child_frame_id"] == "flange"
        np.testing.assert_allclose(T, densort.Dynamics(robot).forward_kinematics(st["q"][10 * k]), atol=1e-9)
    # Foxglove's own messages: joint states (measured, reference), the supervisor's log, at every status
    names = [f"joint{i}" for i in range(1, 7)]
    fj = [json.loads(m.data) for _, m in msgs["/joint_states"]]
    fr = [json.loads(m.data) for _, m in msgs["/joint_states/reference"]]
    assert len(fj) == len(fr) == n and all([j["name"] for j in m["joints"]] == names for m in fj + fr)
    for got, fields in (
        (fj, {"position": "q", "velocity": "qd", "effort": "tau_cmd"}),
        (fr, {"position": "q_ref", "velocity": "qd_ref", "acceleration": "qdd_ref"}),
    ):
        for k, col in fields.items():
            np.testing.assert_array_equal([[j[k] for j in m["joints"]] for m in got], st[col], err_msg=k)
    assert [m["timestamp"] for m in fj] == [j["timestamp"] for j in js]
    logs = [json.loads(m.data) for _, m in msgs["/densort/log"]]
    assert [lg["message"] for lg in logs] == [f"cycle {e['cycle']}: {e['text']}" for e in ev]
    assert logs[-1]["level"] == 4 and {lg["level"] for lg in logs if "refused" in lg["message"]} == {3}
    schemas = {s.name: s for s in summary.schemas.values()}
    for topic, want in (
        ("/joint_states", "foxglove.JointStates"),
        ("/densort/log", "foxglove.Log"),
        ("/tf", "foxglove.FrameTransforms"),
    ):
        assert msgs[topic][0][0].name == want
        assert json.loads(schemas[want].data) == load_foxglove(want.split(".")[1])
        # what foxglove-sdk's own encoder makes of the message is the message (every field name and value)
        for _, m in (msgs[topic][0], msgs[topic][-1]):
            _same_as_foxglove(want, json.loads(m.data))
    # every message of every topic valid under its schema (JSON Schema, as a viewer checks it)
    import jsonschema

    for items in msgs.values():
        v = jsonschema.Draft202012Validator(json.loads(items[0][0].data))
        for _, m in items[:: max(1, len(items) // 200)] + items[-1:]:
            v.validate(json.loads(m.data))
    # the URDF goes along: a message, an attachment, parsable, with the arm's visuals
    urdf = json.loads(msgs["/robot_description"][0][1].data)["data"]
    assert "<cylinder" in urdf and 'name="joint6"' in urdf
    assert summary.statistics.attachment_count == 1 and summary.statistics.metadata_count == 1


def load_foxglove(name):
    from densort.link.foxglove_schemas import load

    return load(name)


def _same_as_foxglove(schema_name, d):
    """Build foxglove-sdk's message from the JSON (its constructors refuse an unknown field), encode it
    with the SDK, decode the bytes by the SDK's protobuf descriptor, and compare with the JSON."""
    import foxglove.messages as fm
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    def build(schema, v):
        if schema.get("title") == "time":
            return fm.Timestamp(sec=v["sec"], nsec=v["nsec"])
        if "oneOf" in schema:
            name = next(o["title"] for o in schema["oneOf"] if o["const"] == v)
            return getattr(fm.LogLevel, name.capitalize())
        if schema.get("type") == "array":
            return [build(schema["items"], x) for x in v]
        if schema.get("type") == "object":
            cls = getattr(fm, schema["title"].split(".")[1])
            return cls(**{k: build(schema["properties"][k], x) for k, x in v.items()})
        return v

    cls = getattr(fm, schema_name.split(".")[1])
    data = build(load_foxglove(schema_name.split(".")[1]), d).encode()
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(cls.get_schema().data).file:
        pool.Add(f)
    pb = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name)).FromString(data)

    def same(p, v, where):
        if isinstance(v, dict) and set(v) == {"sec", "nsec"}:
            assert (p.seconds, p.nanos) == (v["sec"], v["nsec"]), where
        elif isinstance(v, dict):
            for k, x in v.items():
                same(getattr(p, k), x, f"{where}.{k}")
        elif isinstance(v, list):
            assert len(p) == len(v), where
            for i, x in enumerate(v):
                same(p[i], x, f"{where}[{i}]")
        else:
            assert p == v, (where, p, v)

    same(pb, d, schema_name)


def test_the_foxglove_schemas_shipped_are_foxglove_sdks_own():
    from densort.link.foxglove_schemas import NAMES, derive, load

    for name in NAMES:
        assert load(name) == derive(name), f"data/foxglove/{name}.json: rerun python -m densort.link.foxglove_schemas"
    assert load("Log")["properties"]["level"]["oneOf"][4] == {"title": "ERROR", "const": 4}


@pytest.mark.process
@need_netns
def test_convert_keeps_what_a_broken_log_holds_and_refuses_what_is_no_log(engine_log, tmp_path, capsys):
    from densort.cli import main
    from densort.link.export import convert

    log_path, _ = engine_log
    cut = tmp_path / "cut.lcmlog"
    data = log_path.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3 + 17])  # breaks mid-event
    counts = convert(cut, tmp_path / "cut.mcap")
    assert "the log breaks at byte" in capsys.readouterr().err
    n = len(read_log(cut)["DENSORT_STATUS"]["cycle"])  # what the reader keeps, up to the damage
    assert counts["/densort/joint_states"] == n and n > 500
    msgs, _ = _mcap_messages(tmp_path / "cut.mcap")
    assert len(msgs["/densort/joint_states"]) == n
    bad = tmp_path / "not.lcmlog"
    bad.write_bytes(b"PK\x03\x04 a zip file, say")
    assert main(["convert", str(bad), str(tmp_path / "x.mcap")]) == 2
    assert "not an LCM log" in capsys.readouterr().err
    assert not (tmp_path / "x.mcap").exists() and not (tmp_path / "x.mcap.part").exists()
    assert main(["convert", str(tmp_path / "missing.lcmlog"), str(tmp_path / "y.mcap")]) == 2


@pytest.mark.process
@need_netns
def test_the_html_report_holds_figures_metrics_events_config_and_versions(engine_log, tmp_path):
    from densort.cli import main

    log_path, cfg = engine_log
    assert main(["plot", str(log_path), "--html", "--out", str(tmp_path / "p"), "--config", str(cfg)]) == 0
    out = tmp_path / "p" / "run.html"  # the default name: OUT/LOGNAME.html
    page = out.read_text()
    imgs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(imgs) >= 3 and all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" for i in imgs)
    assert "http" not in page.replace("http-equiv", "")  # self-contained: nothing to fetch
    from html.parser import HTMLParser

    class Refs(HTMLParser):  # every address in the page's markup and style
        refs: ClassVar[list] = []

        def handle_starttag(self, tag, attrs):
            self.refs += [(tag, k, v) for k, v in attrs if k in ("src", "href", "action", "data", "poster")]
            assert tag not in ("script", "link", "iframe", "object", "embed", "base"), tag

    r = Refs()
    r.feed(page)
    assert len(r.refs) == len(imgs) and all(v.startswith("data:image/png;base64,") for _, _, v in r.refs), r.refs
    assert "url(" not in page and "@import" not in page
    st = read_log(log_path)["DENSORT_STATUS"]
    peak = np.abs(np.degrees(st["q"] - st["q_ref"])).max(0)  # independent of experiments.metrics
    rows = re.findall(r"<tr><td>(\d)</td><td>([0-9.]+)</td>", page)
    assert [int(j) for j, _ in rows] == [1, 2, 3, 4, 5, 6]
    np.testing.assert_allclose([float(v) for _, v in rows], peak, atol=6e-4)
    assert "HOLDING -&gt; TRACKING" in page and "ESTOP" in page and "undecodable" in page.lower()
    assert "ctpid_vs" in page and "max_rate" not in page and "schedule:" in page  # the config file, shown
    assert f"<th>densort</th><td>{densort.__version__}</td>" in page


@pytest.mark.process
@need_netns
def test_the_live_foxglove_stream_carries_every_status_and_the_urdf(procs, client):
    import asyncio
    import struct

    import aiohttp

    from densort.link.export import TOPICS
    from densort.link.live import FoxgloveBridge

    procs.engine()
    client.status()
    bridge = FoxgloveBridge(URL, port=0)
    try:

        async def run():
            async with (
                aiohttp.ClientSession() as s,
                s.ws_connect(
                    f"ws://127.0.0.1:{bridge.port}/", protocols=["foxglove.sdk.v1", "foxglove.websocket.v1"]
                ) as ws,
            ):
                channels = {}
                info = None
                while len(channels) < len(TOPICS):
                    m = await ws.receive(timeout=5)
                    d = json.loads(m.data)
                    if d["op"] == "serverInfo":
                        info = d
                    elif d["op"] == "advertise":
                        channels.update({c["topic"]: c for c in d["channels"]})
                assert info is not None and "clientPublish" not in info.get("capabilities", [])
                want = {"/densort/joint_states": 1, "/robot_description": 2, "/tf": 3}
                await ws.send_str(
                    json.dumps(
                        {
                            "op": "subscribe",
                            "subscriptions": [{"id": sid, "channelId": channels[t]["id"]} for t, sid in want.items()],
                        }
                    )
                )
                got = {1: [], 2: [], 3: []}
                deadline = time.monotonic() + 10
                while (len(got[1]) < 600 or not got[2]) and time.monotonic() < deadline:
                    m = await ws.receive(timeout=5)
                    if m.type != aiohttp.WSMsgType.BINARY or m.data[0] != 1:
                        continue
                    (sid,) = struct.unpack_from("<I", m.data, 1)
                    got[sid].append(json.loads(m.data[13:]))
                return channels, got

        channels, got = asyncio.run(run())
    finally:
        bridge.close()
    assert channels["/densort/joint_states"]["schemaName"] == "densort.JointStates"
    assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    assert channels["/joint_states"]["schemaName"] == "foxglove.JointStates"
    assert channels["/densort/log"]["schemaName"] == "foxglove.Log"
    cyc = np.array([j["cycle"] for j in got[1]])
    assert len(cyc) >= 600 and np.all(np.diff(cyc) == 1), "every status, in order"
    tf = got[3]
    assert 0.05 * len(cyc) < len(tf) < 0.2 * len(cyc)  # /tf at a tenth of the rate
    assert "<cylinder" in got[2][0]["data"] and bridge.dropped == 0
