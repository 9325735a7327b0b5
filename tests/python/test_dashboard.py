"""The live dashboard in a real headless browser (Debian's chromium
driven by selenium), inside the network namespace with a real engine; its
aggregation, token and kinematics without one."""

import hashlib
import hmac
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import densort
from densort.lcmtypes import status_t, timing_t
from densort.link import auth
from densort.viz.dashboard import Aggregator, merge, page_token
from engine_procs import URL, need_netns

MOVED = np.radians([45, 45, 135, 45, 45, 45])
START = np.radians([0, 0, 90, 0, 0, 0])
SHOTS = Path(os.environ.get("DENSORT_SCREENSHOT_DIR", Path(__file__).resolve().parents[2] / "build" / "screenshots"))


# ---------------------------------------------------------------- no network needed
def test_the_token_is_an_hmac_of_a_fixed_label_under_the_key():
    key = bytes(range(32))
    want = hmac.new(key, b"densort dashboard token v1", hashlib.sha256).hexdigest()[:32]
    assert page_token(key) == want
    assert page_token(bytes(32)) != want  # another key, another token
    a, b = page_token(None), page_token(None)  # --insecure: random per run
    assert re.fullmatch(r"[0-9a-f]{32}", a) and a != b


def _status(cycle, state=1, refusals=0, last_refusal=0, q=None, fault=0, fresh=True):
    s = status_t()
    s.utime, s.cycle, s.njoints = 1_000_000 + cycle * 1000, cycle, 6
    s.q = list(q if q is not None else np.full(6, 0.01 * cycle))
    s.q_ref = [0.0] * 6
    s.e = list(np.asarray(s.q) - np.asarray(s.q_ref))
    s.tau_cmd = [float(np.sin(cycle + j)) for j in range(6)]
    s.state, s.fault_code, s.refusals, s.last_refusal = state, fault, refusals, last_refusal
    s.drive, s.drive_fresh, s.drive_rtt_us, s.drive_misses = 1, fresh, 100.0 + cycle, 0 if fresh else 1
    s.controller, s.authenticated = 2, True
    return s


def test_frames_cover_every_cycle_with_min_max_last_and_the_events_between_them():
    agg = Aggregator()
    first = [_status(c) for c in range(0, 40)]
    second = [
        _status(c, state=2 if c >= 50 else 1, refusals=(3 if c >= 45 else 0), last_refusal=14, fresh=c % 4 != 0)
        for c in range(40, 80)
        if c != 60
    ]  # cycle 60 lost
    second.insert(5, second[4])  # a duplicate datagram
    for s in first:
        agg.add("status", s)
    f1 = agg.take()
    for s in second:
        agg.add("status", s)
    f2 = agg.take()
    assert agg.take() is None  # nothing new
    assert f1["cycles"] == [0, 39] and f1["n"] == 40 and f1["gaps"] == 0
    assert f2["cycles"] == [40, 79] and f2["n"] == 39 and f2["gaps"] == 1  # contiguous ranges, the loss counted
    q = np.degrees([s.q for s in second if s is not second[4]])
    assert np.allclose(f2["series"]["q"]["min"], q.min(0)) and np.allclose(f2["series"]["q"]["max"], q.max(0))
    assert np.allclose(f2["series"]["q"]["last"], np.degrees(second[-1].q))
    tau = np.array([s.tau_cmd for s in second])
    assert np.allclose(f2["series"]["tau"]["max"], tau.max(0)) and np.allclose(f2["series"]["tau"]["min"], tau.min(0))
    assert f2["drive"]["fresh"] == sum(1 for s in second[:5] + second[6:] if s.drive_fresh)
    assert f2["drive"]["rtt_max"] == 179.0 and f2["drive"]["misses_max"] == 1
    texts = [e["text"] for e in f2["events"]]
    assert "HOLDING -> TRACKING" in texts and any("refused 3 messages" in t and "(14)" in t for t in texts)
    assert f2["states"] == [[50, 2, 0]]
    assert agg.received == 79 and agg.missing == 1

    # a page that missed the first frame gets both merged, with nothing lost
    agg2 = Aggregator()
    for s in first + second:
        agg2.add("status", s)
    both = agg2.take()
    m = merge(f1, f2)
    assert m["cycles"] == both["cycles"] and m["n"] == both["n"] and m["gaps"] == both["gaps"]
    for k in both["series"]:
        for part in ("min", "max", "last"):
            assert np.allclose(m["series"][k][part], both["series"][k][part]), (k, part)
    assert m["drive"]["fresh"] == both["drive"]["fresh"] and m["drive"]["rtt_max"] == both["drive"]["rtt_max"]
    # HOLDING at cycle 0 is an event of the first frame; the merged events are both frames' in order
    assert [e["text"] for e in m["events"]] == [e["text"] for e in f1["events"] + f2["events"]]

    t = timing_t()
    t.cycles, t.wake_p99_us = 80, 12.5
    agg.add("timing", t)
    only = agg.take()
    assert only["timing"]["wake_p99_us"] == 12.5 and "cycles" not in only
    assert merge(f2, only)["timing"]["wake_p99_us"] == 12.5 and merge(f2, only)["cycles"] == [40, 79]


def test_a_non_finite_value_reaches_the_page_as_null():
    from densort.viz.dashboard import _finite

    agg = Aggregator()
    agg.add("status", _status(1, q=[float("nan")] + [0.0] * 5, state=4, fault=22))
    f = agg.take()
    text = json.dumps(_finite(f), allow_nan=False)
    assert json.loads(text)["series"]["q"]["last"][0] is None
    assert "non" in f["fault"] and f["state_name"] == "FAULT"


def test_the_viewers_chain_agrees_with_the_engine_model(rng):
    from densort.model.kinematics import axis_angle, load_chain, quaternion, viewer_urdf

    robot = densort.vp6242()
    kdl = densort.Dynamics(robot)  # KDL's chain from the same file: the independent reference
    chain = load_chain()
    assert [j.name for j in chain.moving] == [f"joint{i}" for i in range(1, 7)]
    for _ in range(50):
        q = rng.uniform(robot.q_min, robot.q_max)
        np.testing.assert_allclose(chain.flange(q), kdl.forward_kinematics(q), atol=1e-12)
        R = axis_angle(rng.normal(size=3), rng.uniform(-np.pi, np.pi))
        x, y, z, w = quaternion(R)  # back to a matrix (Hamilton convention)
        Rq = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        np.testing.assert_allclose(Rq, R, atol=1e-12)
    import xml.etree.ElementTree as ET

    root = ET.fromstring(viewer_urdf(chain))
    vis = {l.get("name"): l.find("visual") for l in root.findall("link")}
    assert all(vis[f"link{i}"] is not None for i in range(1, 6)) and vis["base_link"] is not None
    # the visual cylinder of link2 reaches joint3's origin, 0.21 m up its z axis
    assert float(vis["link2"].find("geometry/cylinder").get("length")) == pytest.approx(0.21)
    with pytest.raises(ValueError, match="no joint chain"):
        load_chain(densort.data_path("vp6242.urdf"), tip="gripper")


# ---------------------------------------------------------------- the browser, through the real processes
def _browser(width=1500, height=1250):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    # no proxy auto-detection, no background fetches: nothing to wait for in a namespace without a network
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-proxy-server",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-extensions",
        f"--window-size={width},{height}",
        "--hide-scrollbars",
    ):
        opts.add_argument(a)
    opts.binary_location = "/usr/bin/chromium"
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)


def _start_dashboard(procs, extra=()):
    p = subprocess.Popen(
        [sys.executable, "-m", "densort.cli", "dashboard", "--url", URL, "--port", "0", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    procs.procs.append(p)
    return p


def _dashboard_url(p):
    line = p.stdout.readline()
    m = re.search(r"(http://127\.0\.0\.1:\d+/)\?token=([0-9a-f]{32})", line)
    assert m, (line, p.stderr.read() if p.poll() is not None else "")
    return m.group(1), m.group(2)


def _wait(driver, js, timeout=10.0, what="the page"):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout, poll_frequency=0.05).until(
        lambda d: d.execute_script("return " + js), message=f"{what}: {js}"
    )


@pytest.mark.browser
@pytest.mark.process
@need_netns
def test_the_page_shows_the_arm_live_and_acts_only_with_the_token(procs, client, tmp_path):
    log_path = tmp_path / "dash.lcmlog"
    logger = procs.logger(log_path)
    # the shipped config with a 5 s lease: the test client must keep its lease through the browser's round
    # trips on a loaded machine (lease expiry itself is tested in test_authority.py)
    cfg = tmp_path / "engine.yaml"
    text = densort.data_path("engine/thesis.yaml").read_text()
    for rel in ("scenarios/thesis.yaml", "gains/certified.yaml"):
        text = text.replace(f" {rel}", f" {densort.data_path(rel)}")
    cfg.write_text(text + "lease_timeout_ms: 5000\n")
    eng = procs.engine(cfg, quiet=False)
    client.status()
    dash = _start_dashboard(procs)
    driver = _browser()  # starts while the dashboard does
    changes = []  # (cycle, state, lease holder) whenever one changes: said on a failure
    q_at = {}  # cycle -> the engine's q [deg], as this client received it

    def note(kind, m):
        if kind != "status":
            return
        q_at[m.cycle] = np.degrees(m.q)
        if not changes or changes[-1][1:] != (m.state, m.lease_holder):
            changes.append((m.cycle, m.state, m.lease_holder))

    client.add_listener(note)
    try:
        base, token = _dashboard_url(dash)
        assert token == page_token(auth.load_key(os.environ["DENSORT_KEY_FILE"]))
        # ---- without the token: the page shows the arm, its buttons are off, and the server refuses them
        driver.get(base)
        _wait(driver, "window.densort.nFrames > 10", what="frames on the view-only page")
        assert driver.find_element("id", "mode").text == "view-only"
        assert not driver.find_element("id", "estop").is_enabled()
        driver.execute_script(
            "window.densort.send('estop'); window.densort.send('hold')"
        )  # past the greyed-out buttons
        _wait(driver, "window.densort.replies.length >= 2", what="the server's answer")
        replies = driver.execute_script("return window.densort.replies")
        assert all(not r["ok"] and "view-only" in r["text"] for r in replies), replies
        driver.get(base + "?token=" + "0" * 32)  # a wrong token: the same
        _wait(driver, "window.densort.hello !== null && window.densort.nFrames > 3")
        driver.execute_script("window.densort.send('estop')")
        _wait(driver, "window.densort.replies.length >= 1")
        assert "view-only" in driver.execute_script("return window.densort.replies[0].text")
        # the server answered after it refused: had it sent a stop, the engine would apply it within a
        # cycle or two; 100 cycles on, nothing changed since the engine started
        c0 = client.status().cycle
        s = client.wait_for(lambda s: s.cycle >= c0 + 100, 2.0)
        assert s.state == 1 and s.fault_code == 0 and len(changes) == 1, changes  # nothing acted
        # everything the page loaded came from the dashboard (the package): nothing from elsewhere
        loaded = driver.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
        assert loaded and all(u.startswith(base) for u in loaded), loaded

        # ---- with the token: HOLD and RESUME by the authority rules, the values of a move, ESTOP
        driver.get(base + "?token=" + token)
        _wait(driver, "window.densort.canAct === true && window.densort.nFrames > 5", what="the token page")
        assert "token" not in driver.current_url  # taken out of the address bar
        assert driver.find_element("id", "mode").text == "controls active"

        def click(name, n):
            driver.find_element("id", name).click()
            _wait(driver, f"window.densort.replies.length >= {n}", what=f"the reply to {name}")
            return driver.execute_script(f"return window.densort.replies[{n - 1}]")

        # HOLD needs no lease; RESUME needs it, and the test's client holds it
        client.acquire()
        r = click("hold", 1)
        assert r["ok"], r
        _wait(driver, "window.densort.last.state === 3", what="PAUSED on the page")
        r = click("resume", 2)
        assert not r["ok"] and "lease" in r["text"], (r, client.client_id, changes)
        assert client.status().state == 3
        client.release()
        r = click("resume", 3)  # now free: taken and given back
        assert r["ok"], r
        try:
            client.wait_for(lambda s: s.state == 1 and s.lease_holder == 0, 2.0)  # no move was cut: HOLDING
        except Exception:
            raise AssertionError(f"after RESUME {r}: {changes}") from None

        # values update while the arm moves
        client.move(MOVED, 4.0, wait=False)
        _wait(driver, "window.densort.last.state === 2", what="TRACKING on the page")
        q1 = driver.execute_script("return window.densort.last.series.q.last")
        _wait(
            driver,
            f"window.densort.last.series.q.last.some((v, j) => Math.abs(v - {q1}[j]) > 2)",
            5.0,
            what="the angles changing on the page",
        )  # degrees: the arm moves
        cycle, q2 = driver.execute_script("return [window.densort.last.cycles[1], window.densort.last.series.q.last]")
        client.wait_for(lambda s: s.cycle >= cycle, 2.0)  # this client has it too
        assert cycle in q_at, f"cycle {cycle} never reached the test's client (UDP)"
        np.testing.assert_allclose(q2, q_at[cycle], atol=1e-9)  # the engine's arm at that cycle
        # the page's FK (JavaScript) of the shown angles == the engine model's (KDL)
        qd, T = driver.execute_script(
            "const d = window.densort.last.series.q.last;"
            "const t = window.densort.fk(d.map(v => v * Math.PI / 180));"
            "return [d, t[t.length - 1]];"
        )
        np.testing.assert_allclose(
            np.reshape(T, (4, 4)), densort.Dynamics(densort.vp6242()).forward_kinematics(np.radians(qd)), atol=1e-9
        )
        _wait(
            driver,
            f"window.densort.last.series.q.last.some((v, j) => Math.abs(v - {q1}[j]) > 15)",
            5.0,
            what="15 degrees of the move",
        )
        # every panel the page promises is filled in: supervisor, timing, drive link, a chart per signal and joint
        _wait(driver, "document.getElementById('tm-wake').textContent.endsWith('µs')", 3.0, what="the loop timing")
        text = {
            k: driver.find_element("id", k).text
            for k in ("sv-state", "sv-lease", "tm-wake", "tm-overruns", "dr-kind", "dr-fresh", "dr-rtt", "st-counts")
        }
        assert text["sv-state"].startswith("TRACKING, moving") and text["sv-lease"].startswith(str(client.client_id))
        assert re.fullmatch(r"[0-9.]+ / [0-9.]+ / [0-9.]+ / [0-9.]+ µs", text["tm-wake"]), text
        assert re.fullmatch(r"\d+ in \d+ cycles \(late \+ skipped deadlines\)", text["tm-overruns"]), text
        assert text["dr-kind"] == "sim", text
        assert re.fullmatch(r"100\.0 % \(\d+ of \d+\)", text["dr-fresh"]) and text["st-counts"].endswith(" / 0"), text
        assert driver.execute_script(
            "return ['cq', 'ce', 'ct'].every(k => [0, 1, 2, 3, 4, 5].every("
            "i => document.getElementById(k + i).width > 0))"
        )
        SHOTS.mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(str(SHOTS / "dashboard.png"))  # mid-move, for docs/dashboard.md
        # ESTOP from the page stops the arm
        r = click("estop", 4)
        assert r["ok"], r
        s = client.wait_for(lambda s: s.state == 5, 2.0)
        assert s.fault_code == 24 and all(t == 0 for t in s.tau_cmd)
        _wait(driver, "document.getElementById('state').textContent === 'ESTOP'", what="ESTOP on the page")
        assert driver.find_element("id", "why").text == "ESTOP: e-stop (24)"
        frames = driver.execute_script(
            "return window.densort.frames.map(f => [f.cycles[0], f.cycles[1], f.n, f.totals.missing])"
        )
        totals = driver.execute_script("return window.densort.last.totals")
    finally:
        driver.quit()
    # the page's frames cover every cycle: contiguous ranges, every status in one, none missing
    f = np.array(frames)
    assert len(f) > 30
    assert np.all(f[1:, 0] == f[:-1, 1] + 1), "cycle ranges of consecutive frames must join"
    assert np.all(f[:, 2] == f[:, 1] - f[:, 0] + 1) and totals["missing"] == 0, totals
    # the engine published every status with the page open (its own count) ...
    procs.stop(dash)
    assert procs.stop(eng) == 0
    err = eng.stderr.read()
    m = re.search(r"(\d+) status published, (\d+) dropped", err)
    assert m and int(m.group(2)) == 0 and int(m.group(1)) > 2000, err[-500:]
    procs.stop_logger(logger)
    # ... and a logger on the group saw the stream as without a dashboard (UDP to it may lose a few)
    from densort.link.logs import read_log

    cyc = read_log(log_path)["DENSORT_STATUS"]["cycle"]
    assert (np.diff(cyc) == 1).mean() > 0.995


@pytest.mark.process
@need_netns
def test_the_server_refuses_foreign_hosts_origins_and_commands_without_the_token(procs, client):
    import asyncio

    import aiohttp
    from aiohttp import web

    from densort.viz.dashboard import Dashboard

    procs.engine()
    client.status()
    dash = Dashboard(URL)  # in this process: the same app the CLI serves
    token = dash.token

    async def run():
        runner = web.AppRunner(dash.app(), access_log=None)
        await runner.setup()
        site = web.TCPSite(runner, "127.0.0.1", 0)
        await site.start()
        port = dash.port = runner.addresses[0][1]
        base = f"http://127.0.0.1:{port}/"
        try:
            async with aiohttp.ClientSession() as s:
                r = await s.get(base, headers={"Host": f"evil.example:{port}"})  # DNS rebinding
                assert r.status == 403
                r = await s.get(base + "static/dashboard.py")
                assert r.status == 404
                r = await s.get(base)
                assert r.status == 200 and "frame-ancestors 'none'" in r.headers["Content-Security-Policy"]
                assert r.headers["Referrer-Policy"] == "no-referrer"
                with pytest.raises(aiohttp.WSServerHandshakeError):  # a foreign page's socket
                    await s.ws_connect(base + "ws?token=" + token, headers={"Origin": "http://evil.example"})
                async with s.ws_connect(base + "ws", headers={"Origin": f"http://localhost:{port}"}) as ws:
                    hello = json.loads((await ws.receive()).data)  # no token: view-only
                    assert hello["type"] == "hello" and hello["can_act"] is False
                    await ws.send_str(json.dumps({"command": "estop", "id": 1}))
                    await ws.send_str("{not json")
                    await ws.send_str(json.dumps({"command": "reset", "id": 2}))
                    answers = []
                    while len(answers) < 3:
                        m = json.loads((await ws.receive(timeout=5)).data)
                        if m["type"] == "reply":
                            answers.append(m)
                    assert "view-only" in answers[0]["text"] and not answers[0]["ok"]
                    assert answers[1]["text"] == "malformed request"
                    assert "unknown command" in answers[2]["text"]
                    frame = None
                    while frame is None:
                        m = json.loads((await ws.receive(timeout=5)).data)
                        frame = m if m["type"] == "frame" and "cycles" in m else None
                    assert frame["state_name"] == "HOLDING"  # nothing acted
                async with s.ws_connect(base + "ws?token=" + token) as ws:
                    hello = json.loads((await ws.receive()).data)
                    assert hello["can_act"] is True
                    await ws.send_str(json.dumps({"command": "hold", "id": 7}))
                    while True:
                        m = json.loads((await ws.receive(timeout=5)).data)
                        if m["type"] == "reply":
                            break
                    assert m["ok"] and m["id"] == 7
        finally:
            await runner.cleanup()

    asyncio.run(run())
    assert client.wait_for(lambda s: s.state == 3, 2.0).state == 3  # HOLD with the token only
    assert [a["name"] for a in dash.actions] == ["hold"]
