// densort dashboard page (docs/dashboard.md). No libraries: canvas strip charts
// and a canvas 3D view of the arm from its URDF chain (origins, axes).
//
// The server sends one "hello" and then ~30 "frame" messages per second; each
// frame aggregates every status of its cycle range: min / max / last per joint
// signal (drawn as a band and a line, so a 1 ms spike is never decimated away),
// the supervisor's changes and refusals, the drive link's and the timing's
// counters. The token (from the URL the server printed) is kept for this tab
// only and taken out of the address bar.
"use strict";
(function () {
  const WINDOW_S = 10;                       // seconds of history in the charts
  const COLOURS = ["#2563eb", "#dc2626", "#059669", "#d97706", "#7c3aed", "#0891b2"];
  const STATE_NAMES = {1: "HOLDING", 2: "TRACKING", 3: "PAUSED", 4: "FAULT", 5: "ESTOP"};
  const $ = (id) => document.getElementById(id);

  // ---------------------------------------------------------------- token
  const params = new URLSearchParams(location.search);
  let token = params.get("token");
  if (token !== null) {
    sessionStorage.setItem("densort-token", token);
    history.replaceState(null, "", location.pathname);      // not in the address bar, history or a screenshot
  } else {
    token = sessionStorage.getItem("densort-token");
  }

  // ---------------------------------------------------------------- state
  const state = { hello: null, frames: [], last: null, canAct: false, nFrames: 0, fps: 0, replies: [],
                  events: [], cam: { az: -0.9, el: 0.35 }, dirty: true, ws: null, nextId: 1 };
  window.densort = state;                    // for the tests and the curious (read-only use)

  // ---------------------------------------------------------------- kinematics (URDF convention)
  // T = Trans(xyz) Rz(yaw) Ry(pitch) Rx(roll) Rot(axis, q), 4x4 row-major arrays.
  function mul(A, B) {
    const C = new Array(16).fill(0);
    for (let i = 0; i < 4; i++) for (let k = 0; k < 4; k++) {
      const a = A[4 * i + k];
      if (a !== 0) for (let j = 0; j < 4; j++) C[4 * i + j] += a * B[4 * k + j];
    }
    return C;
  }
  function rot3(R) { return [R[0], R[1], R[2], 0, R[3], R[4], R[5], 0, R[6], R[7], R[8], 0, 0, 0, 0, 1]; }
  function rpy(r, p, y) {
    const cr = Math.cos(r), sr = Math.sin(r), cp = Math.cos(p), sp = Math.sin(p), cy = Math.cos(y), sy = Math.sin(y);
    return rot3([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
                 sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
                 -sp, cp * sr, cp * cr]);
  }
  function axisAngle(k, a) {                   // Rodrigues
    const n = Math.hypot(k[0], k[1], k[2]), x = k[0] / n, y = k[1] / n, z = k[2] / n;
    const c = Math.cos(a), s = Math.sin(a), v = 1 - c;
    return rot3([c + x * x * v, x * y * v - z * s, x * z * v + y * s,
                 y * x * v + z * s, c + y * y * v, y * z * v - x * s,
                 z * x * v - y * s, z * y * v + x * s, c + z * z * v]);
  }
  // link frame poses in the base frame for joint angles q [rad]; returns [{link, T}]
  function fk(q) {
    const chain = state.hello.chain;
    let T = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];
    const out = [{ link: chain.base, T: T, radius: chain.joints.length ? chain.joints[0].radius : 0.03 }];
    let i = 0;
    for (const j of chain.joints) {
      const O = mul([1, 0, 0, j.xyz[0], 0, 1, 0, j.xyz[1], 0, 0, 1, j.xyz[2], 0, 0, 0, 1], rpy(j.rpy[0], j.rpy[1], j.rpy[2]));
      T = mul(T, O);
      if (j.type === "revolute" || j.type === "continuous") T = mul(T, axisAngle(j.axis, q[i++]));
      out.push({ link: j.child, T: T, radius: j.radius });
    }
    return out;
  }
  state.fk = (q) => fk(q).map((p) => p.T);

  // ---------------------------------------------------------------- 3D view (orthographic, drag to turn)
  const arm = $("arm");
  function project(p, w, h, scale) {
    const { az, el } = state.cam;
    const x1 = Math.cos(az) * p[0] - Math.sin(az) * p[1];
    const y1 = Math.sin(az) * p[0] + Math.cos(az) * p[1];
    const depth = Math.cos(el) * y1 - Math.sin(el) * p[2];
    const up = Math.sin(el) * y1 + Math.cos(el) * p[2];
    return [w / 2 + scale * x1, h * 0.88 - scale * up, depth];
  }
  function drawArm() {
    const g = arm.getContext("2d"), w = arm.width, h = arm.height, s = h / 0.95;
    g.clearRect(0, 0, w, h);
    g.lineWidth = 1; g.strokeStyle = "#e2e4e9";
    for (let v = -0.4; v <= 0.401; v += 0.1) {        // the floor: a 0.8 m grid, 0.1 m lines
      let a = project([v, -0.4, 0], w, h, s), b = project([v, 0.4, 0], w, h, s);
      g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
      a = project([-0.4, v, 0], w, h, s); b = project([0.4, v, 0], w, h, s);
      g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
    }
    const o = project([0, 0, 0], w, h, s);
    [[0.1, 0, 0, "#dc2626", "x"], [0, 0.1, 0, "#16a34a", "y"], [0, 0, 0.1, "#2563eb", "z"]].forEach((a) => {
      const p = project(a, w, h, s);
      g.strokeStyle = a[3]; g.lineWidth = 2; g.beginPath(); g.moveTo(o[0], o[1]); g.lineTo(p[0], p[1]); g.stroke();
      g.fillStyle = a[3]; g.fillText(a[4], p[0] + 3, p[1]);
    });
    const f = state.last;
    if (!state.hello || !f || !f.series) return;
    const rad = (v) => v.map((d) => (d === null ? 0 : d * Math.PI / 180));
    const poses = (q) => fk(rad(q)).map((p) => ({ p: project([p.T[3], p.T[7], p.T[11]], w, h, s), r: p.radius }));
    const ref = poses(f.series.q_ref.last), meas = poses(f.series.q.last);
    const bad = f.state >= 4;
    for (let i = 1; i < meas.length; i++) {
      g.strokeStyle = bad ? "#9ca3af" : "#4b5563"; g.lineCap = "round";
      g.lineWidth = Math.max(3, 2 * meas[i - 1].r * s);
      g.beginPath(); g.moveTo(meas[i - 1].p[0], meas[i - 1].p[1]); g.lineTo(meas[i].p[0], meas[i].p[1]); g.stroke();
    }
    meas.forEach((p, i) => {
      g.fillStyle = i === meas.length - 1 ? "#111827" : "#f9fafb"; g.strokeStyle = "#111827"; g.lineWidth = 1.5;
      g.beginPath(); g.arc(p.p[0], p.p[1], 4, 0, 2 * Math.PI); g.fill(); g.stroke();
    });
    g.setLineDash([5, 4]); g.strokeStyle = "#f59e0b"; g.lineWidth = 2;     // the reference, over the arm
    g.beginPath(); ref.forEach((p, i) => (i ? g.lineTo(p.p[0], p.p[1]) : g.moveTo(p.p[0], p.p[1]))); g.stroke();
    g.setLineDash([]);
    g.fillStyle = "#6b7280";
    g.fillText(`q = [${f.series.q.last.map((v) => (v === null ? "–" : v.toFixed(1))).join(", ")}] deg`, 8, h - 8);
  }
  let drag = null;
  arm.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; arm.setPointerCapture(e.pointerId); });
  arm.addEventListener("pointerup", () => { drag = null; });
  arm.addEventListener("pointermove", (e) => {
    if (!drag) return;
    state.cam.az += (e.clientX - drag[0]) * 0.01;
    state.cam.el = Math.max(-0.2, Math.min(1.5, state.cam.el + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY]; state.dirty = true;
  });

  // ---------------------------------------------------------------- strip charts
  // lines: [{get(frame) -> {min,max,last} or number, colour, dash, band}], hlines: [{y, colour}]
  function drawChart(c, lines, hlines, unit) {
    const dpr = window.devicePixelRatio || 1, w = Math.round(c.clientWidth * dpr), h = Math.round(c.clientHeight * dpr);
    if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
    const g = c.getContext("2d");
    g.clearRect(0, 0, w, h);
    const fr = state.frames;
    if (!fr.length) return;
    const t1 = fr[fr.length - 1].t, t0 = t1 - WINDOW_S;
    let lo = Infinity, hi = -Infinity;
    for (const f of fr) for (const l of lines) {
      const v = l.get(f);
      if (!v) continue;
      if (v.min !== null && v.min < lo) lo = v.min;
      if (v.max !== null && v.max > hi) hi = v.max;
    }
    for (const hl of hlines) { lo = Math.min(lo, hl.y); hi = Math.max(hi, hl.y); }
    if (!isFinite(lo) || !isFinite(hi)) return;
    if (hi - lo < 1e-6) { lo -= 0.5; hi += 0.5; }
    const pad = 0.08 * (hi - lo); lo -= pad; hi += pad;
    const L = 44 * dpr, X = (t) => L + (w - L - 4 * dpr) * (t - t0) / WINDOW_S, Y = (v) => h - 3 * dpr - (h - 6 * dpr) * (v - lo) / (hi - lo);
    g.font = `${10 * dpr}px system-ui`; g.fillStyle = "#6b7280"; g.textAlign = "right";
    g.fillText(fmt(hi - pad) + unit, L - 4 * dpr, 10 * dpr); g.fillText(fmt(lo + pad) + unit, L - 4 * dpr, h - 3 * dpr);
    g.strokeStyle = "#eceef2"; g.lineWidth = dpr; g.strokeRect(L, 0, w - L, h);
    for (const hl of hlines) {
      g.strokeStyle = hl.colour; g.setLineDash([4 * dpr, 3 * dpr]); g.beginPath();
      g.moveTo(L, Y(hl.y)); g.lineTo(w, Y(hl.y)); g.stroke(); g.setLineDash([]);
    }
    for (const l of lines) {
      if (l.band) {                               // min..max of every frame: nothing between frames is hidden
        g.fillStyle = l.band; g.beginPath();
        let first = true;
        for (const f of fr) { const v = l.get(f); if (!v || v.max === null) continue; const x = X(f.t), y = Y(v.max); first ? g.moveTo(x, y) : g.lineTo(x, y); first = false; }
        for (let i = fr.length - 1; i >= 0; i--) { const v = l.get(fr[i]); if (!v || v.min === null) continue; g.lineTo(X(fr[i].t), Y(v.min)); }
        g.closePath(); g.fill();
      }
      g.strokeStyle = l.colour; g.lineWidth = 1.3 * dpr; g.setLineDash(l.dash ? [5 * dpr, 4 * dpr] : []);
      g.beginPath();
      let first = true;
      for (const f of fr) { const v = l.get(f); if (!v || v.last === null) { first = true; continue; } const x = X(f.t), y = Y(v.last); first ? g.moveTo(x, y) : g.lineTo(x, y); first = false; }
      g.stroke(); g.setLineDash([]);
    }
  }
  function fmt(v) { const a = Math.abs(v); return a >= 100 ? v.toFixed(0) : a >= 10 ? v.toFixed(1) : a >= 1 ? v.toFixed(2) : v.toPrecision(2); }
  const pick = (name, j) => (f) => f.series && { min: f.series[name].min[j], max: f.series[name].max[j], last: f.series[name].last[j] };

  function el(tag, cls, text) {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function buildJoints() {                     // DOM calls only: no markup from data, no inline style (CSP)
    const box = $("joints");
    box.replaceChildren();
    state.hello.chain.joints.filter((j) => j.type !== "fixed").forEach((j, i) => {
      const card = el("div", "card joint");
      const h = el("h3");
      const name = el("span", "", `J${i + 1} `);
      name.appendChild(el("span", "muted small", j.name));
      const vals = el("span", "vals");
      vals.id = "v" + i;
      h.append(name, vals);
      const leg = el("div", "legend", "angle [deg]: ");
      const b = el("b", "", "measured");
      b.style.color = COLOURS[i];
      leg.append(b, " (band: min–max per frame), reference dashed");
      const canvas = (id) => { const c = el("canvas"); c.id = id; return c; };
      card.append(h, leg, canvas("cq" + i), el("div", "legend", "tracking error e = q − q_ref [deg]"), canvas("ce" + i),
                  el("div", "legend", `commanded torque [N m], limits ±${state.hello.limits.tau_max[i].toFixed(1)} dashed red`),
                  canvas("ct" + i));
      box.appendChild(card);
    });
  }
  function drawJoints() {
    const lim = state.hello.limits;
    for (let i = 0; i < lim.tau_max.length; i++) {
      const cq = $("cq" + i);
      if (!cq) continue;
      drawChart(cq, [{ get: pick("q", i), colour: COLOURS[i], band: COLOURS[i] + "33" }, { get: pick("q_ref", i), colour: "#111827", dash: true }], [], "°");
      drawChart($("ce" + i), [{ get: pick("e", i), colour: COLOURS[i], band: COLOURS[i] + "33" }], [{ y: 0, colour: "#9ca3af" }], "°");
      drawChart($("ct" + i), [{ get: pick("tau", i), colour: COLOURS[i], band: COLOURS[i] + "33" }],
                [{ y: lim.tau_max[i], colour: "#dc2626" }, { y: -lim.tau_max[i], colour: "#dc2626" }], "");
    }
  }

  // ---------------------------------------------------------------- text
  const num = (v, d = 1) => (v === null || v === undefined ? "–" : Number(v).toFixed(d));
  function addEvents(list) {
    const ol = $("events");
    for (const e of list) {
      const li = document.createElement("li");
      li.className = e.kind;
      li.textContent = (e.cycle ? `cycle ${e.cycle}: ` : "") + e.text;
      ol.insertBefore(li, ol.firstChild);
      state.events.push(e);
    }
    while (ol.children.length > 200) ol.removeChild(ol.lastChild);
  }
  function showFrame(f) {
    if (f.notes) addEvents(f.notes);
    if (f.timing) {
      const t = f.timing;
      $("tm-wake").textContent = `${num(t.wake_p50_us)} / ${num(t.wake_p99_us)} / ${num(t.wake_p999_us)} / ${num(t.wake_max_us)} µs`;
      $("tm-compute").textContent = `${num(t.compute_p50_us)} / ${num(t.compute_p99_us)} / ${num(t.compute_max_us)} µs`;
      // timing_t.overruns: cycles ended after their next deadline + deadlines skipped after a stall
      $("tm-overruns").textContent = `${t.overruns} in ${t.cycles} cycles (late + skipped deadlines)`;
      $("tm-dropped").textContent = `${t.status_dropped}`;
      $("tm-rt").textContent = (t.realtime ? "SCHED_FIFO + mlockall" : "normal (not real-time)") + (t.virtual_clock ? ", virtual clock" : "");
    }
    if (!f.cycles) return;
    if (state.last && f.t < state.last.t) state.frames = [];   // another engine instance: its own clock
    state.last = f;
    state.lastAt = performance.now();
    state.frames.push(f);
    while (state.frames.length && state.frames[0].t < f.t - WINDOW_S - 1) state.frames.shift();
    state.nFrames++;
    addEvents(f.events);
    const b = $("state");
    b.textContent = f.state_name; b.className = "badge s" + f.state;
    $("controller").textContent = f.controller + (f.blending ? " (blending)" : "");
    const why = f.fault ? `${f.state_name}: ${f.fault} (${f.fault_code})` : f.refusal ? `last refusal: ${f.refusal} (${f.last_refusal})` : "";
    $("why").textContent = why;
    $("sv-state").textContent = f.state_name + (f.moving ? ", moving" : "") + (f.saturated ? `, saturated in ${f.saturated} cycles` : "");
    $("sv-fault").textContent = f.fault ? `${f.fault} (${f.fault_code})` : "none";
    $("sv-refusal").textContent = f.refusal ? `${f.refusal} (${f.last_refusal})` : "none";
    $("sv-counts").textContent = `${f.refusals} / ${f.accepted}`;
    $("sv-lease").textContent = f.lease_holder ? `${f.lease_holder} (${num(f.lease_left_ms, 0)} ms left)` : "none";
    $("sv-move").textContent = f.moving ? `moving, ${num(f.move_duration, 2)} s planned` : "at rest";
    if (f.period_ms) $("tm-period").textContent = `${num(f.period_ms[0], 3)} / ${num(f.period_ms[1], 3)} ms`;
    const d = f.drive;
    $("dr-kind").textContent = d.kind;
    $("dr-fresh").textContent = `${(100 * d.fresh / Math.max(1, d.n)).toFixed(1)} % (${d.fresh} of ${d.n})`;
    $("dr-misses").textContent = `${d.misses_max} / ${d.missed}`;
    $("dr-rtt").textContent = d.rtt_last < 0 ? "none" : `${num(d.rtt_last, 0)} / ${num(d.rtt_max, 0)} µs`;
    $("dr-counts").textContent = `${d.received} / ${d.lost} / ${d.rejected}`;
    $("dr-error").textContent = d.error ? "0x" + d.error.toString(16).toUpperCase().padStart(8, "0") : "none";
    $("st-cycles").textContent = `${f.cycles[0]} … ${f.cycles[1]}`;
    $("st-counts").textContent = `${f.totals.received} / ${f.totals.missing}`;
    $("st-frames").textContent = `${f.totals.frames} / ${state.fps.toFixed(0)}`;
    for (let i = 0; i < f.series.q.last.length; i++) {
      const v = $("v" + i);
      if (v) v.textContent = `q ${num(f.series.q.last[i], 2)}°  e ${num(f.series.e.last[i], 3)}°  τ ${num(f.series.tau.last[i], 2)} N m`;
    }
    state.dirty = true;
  }

  // ---------------------------------------------------------------- controls
  function setMode() {
    const m = $("mode");
    m.textContent = state.canAct ? "controls active" : "view-only";
    m.className = "mode" + (state.canAct ? "" : " view");
    m.title = state.canAct ? "this page holds the dashboard token" : (state.hello ? state.hello.view_only_reason : "");
    for (const id of ["hold", "resume", "estop"]) $(id).disabled = !state.canAct;
  }
  function send(command) {
    if (!state.ws || state.ws.readyState !== WebSocket.OPEN) { showReply({ ok: false, text: `${command.toUpperCase()}: not connected` }); return; }
    state.ws.send(JSON.stringify({ command: command, id: state.nextId++ }));
  }
  state.send = send;
  function showReply(r) {
    state.replies.push(r);
    const el = $("reply");
    el.textContent = r.text; el.className = "reply " + (r.ok ? "ok" : "bad");
    addEvents([{ cycle: 0, kind: "action", text: r.text }]);
  }
  ["hold", "resume", "estop"].forEach((c) => $(c).addEventListener("click", () => send(c)));

  // ---------------------------------------------------------------- connection
  function connect() {
    const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws" + (token ? "?token=" + encodeURIComponent(token) : "");
    const ws = new WebSocket(url);
    state.ws = ws;
    ws.onopen = () => { $("conn").textContent = "live"; $("conn").className = "conn on"; };
    ws.onclose = () => {
      $("conn").textContent = "disconnected: retrying"; $("conn").className = "conn off";
      state.canAct = false; setMode();
      setTimeout(connect, 1000);
    };
    ws.onmessage = (ev) => {
      const m = JSON.parse(ev.data);
      if (m.type === "hello") {
        state.hello = m; state.helloAt = performance.now(); state.canAct = m.can_act; setMode(); buildJoints();
        $("events").innerHTML = ""; addEvents(m.events);
        if (m.insecure) $("why").textContent = "engine runs --insecure: nothing is authenticated";
      } else if (m.type === "frame") {
        showFrame(m);
      } else if (m.type === "reply") {
        showReply(m);
      }
    };
  }
  setMode();
  connect();

  // ---------------------------------------------------------------- drawing at the display's rate
  // the page redraws only when a frame came; state.fps: frames received per second
  let fpsFrames = 0, fpsT = performance.now();
  function tick(now) {
    if (state.dirty && state.hello) { drawArm(); drawJoints(); state.dirty = false; }
    const quiet = state.hello && state.ws && state.ws.readyState === WebSocket.OPEN && now - (state.lastAt || state.helloAt) > 2000;
    if (quiet && !state.quiet) { $("state").textContent = "no status"; $("state").className = "badge";
      $("why").textContent = `no status from the engine for 2 s (${state.hello.url})`; }
    state.quiet = quiet;
    if (now - fpsT > 1000) { state.fps = (state.nFrames - fpsFrames) * 1000 / (now - fpsT); fpsFrames = state.nFrames; fpsT = now; }
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);
})();
