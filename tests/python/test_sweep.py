"""Robustness sweeps (docs/sweeps.md): spec, sampling, the real engine per run,
Ray with a killed worker, bit-for-bit replay, maps, robust tuning.

Every sweep here is tiny (short moves, few scenarios) and Ray is limited to
1-2 CPUs; the large sweep is a documented command (docs/sweeps.md)."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest

import densort
from densort.study import sweep as sw

TINY = """
name: tiny
seed: 11
scenarios: {n}
engine: engine/thesis.yaml
base_scenario: thesis
uncertainty:
{uncertainty}
controllers:
{controllers}
moves:
  warmup_s: {warmup}
  sequence:
    - {{q_deg: [5, 5, 95, 5, 5, 5], duration: {move}, hold: {hold}}}
bounds:
  peak_error_deg: 2.5
  settling_s: 2.5
"""
WIDE = """  mass_scale: {uniform: [0.7, 1.3]}
  friction_scale: {loguniform: [0.5, 2.0]}
  payload_mass: {uniform: [0.0, 3.0]}
  payload_com: [{uniform: [-0.05, 0.05]}, {uniform: [-0.05, 0.05]}, {uniform: [0.0, 0.1]}]
  delay_cycles: {choice: [0, 1]}
  encoder_noise_counts: {uniform: [0.0, 2.0]}"""
# a mild one, where every law holds the arm (the thesis payload on the flange's axis)
MILD = """  mass_scale: {uniform: [0.9, 1.1]}
  friction_scale: {uniform: [0.8, 1.25]}
  payload_mass: 1.0
  payload_com: [0, 0, 0.02]
  delay_cycles: {choice: [0, 1]}
  encoder_noise_counts: {uniform: [0.0, 1.0]}"""
TWO = """  - {name: ctpid, controller: ctpid, gains: gains/thesis.yaml}
  - {name: vs_certified, controller: ctpid_vs, gains: gains/certified.yaml}"""
ONE = """  - {name: vs_certified, controller: ctpid_vs, gains: gains/certified.yaml}"""


def tiny_spec(tmp_path, n=2, controllers=TWO, move=0.3, hold=0.3, warmup=0.2, name="tiny.yaml", uncertainty=WIDE):
    p = tmp_path / name
    p.write_text(
        TINY.format(n=n, controllers=controllers, move=move, hold=hold, warmup=warmup, uncertainty=uncertainty)
    )
    return p


# ---------------------------------------------------------------- spec and sampling
def test_spec_errors_name_the_field(tmp_path):
    good = tiny_spec(tmp_path).read_text()
    cases = [
        (good.replace("seed: 11", "seed: 11\ncolour: red"), "unknown field 'colour'"),
        (good.replace("{uniform: [0.7, 1.3]}", "{uniform: [1.3, 0.7]}"), r"uncertainty.mass_scale.uniform"),
        (good.replace("{loguniform: [0.5, 2.0]}", "{loguniform: [0, 2.0]}"), r"friction_scale.loguniform: low"),
        (good.replace("delay_cycles: {choice: [0, 1]}", "delay: 1"), r"uncertainty.delay: unknown parameter"),
        (good.replace("controller: ctpid,", "controller: pd,"), r"controllers\[0\].controller"),
        (good.replace("name: vs_certified", "name: ctpid"), r"controllers\[1\].name"),
        (good.replace("q_deg: [5, 5, 95, 5, 5, 5]", "q_deg: [5, 5]"), r"sequence\[0\].q_deg"),
        (good.replace("duration: 0.3", "duration: .nan"), r"sequence\[0\].duration"),
        (good.replace("payload_mass: {uniform: [0.0, 3.0]}", "payload_mass: {gamma: [1, 2]}"), "unknown distribution"),
        ("[1, 2]", "expected a mapping"),
    ]
    for text, msg in cases:
        p = tmp_path / "bad.yaml"
        p.write_text(text)
        with pytest.raises(sw.SpecError, match=msg):
            sw.load_spec(p)
    with pytest.raises(sw.SpecError, match="cannot read"):
        sw.load_spec(tmp_path / "missing.yaml")


def test_scenarios_are_drawn_per_index_within_their_ranges(tmp_path):
    spec = sw.load_spec(tiny_spec(tmp_path, n=300))
    a = [sw.sample(spec, k) for k in range(300)]
    assert [sw.sample(spec, k) for k in (299, 5, 0)] == [a[299], a[5], a[0]]  # any order, the same draws
    ms = np.array([p["mass_scale"] for p in a])
    fr = np.array([p["friction_scale"] for p in a])
    assert ms.min() >= 0.7 and ms.max() <= 1.3 and ms.std() > 0.1  # uniform(0.7, 1.3): sd 0.173
    assert fr.min() >= 0.5 and fr.max() <= 2.0
    # log-uniform: log(scale) is uniform on [log 0.5, log 2], mean 0
    assert abs(np.log(fr).mean()) < 0.05
    assert {p["delay_cycles"] for p in a} == {0, 1}
    assert all(0 <= p["payload_mass"] <= 3 for p in a)
    assert len({p["noise_seed"] for p in a}) == 300
    # the scenario file carries them to the engine's scenario reader
    import yaml

    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(sw.scenario_dict(spec, a[7])))
    sc = densort._core.load_scenario(str(f))
    base = densort._core.load_scenario(str(densort.data_path("scenarios/thesis.yaml")))
    assert sc.delay_cycles == a[7]["delay_cycles"]
    assert sc.encoder_noise_counts == pytest.approx(a[7]["encoder_noise_counts"])
    assert sc.payload.mass == pytest.approx(a[7]["payload_mass"])
    for j in range(6):
        assert sc.plant.links[j].mass == pytest.approx(base.plant.links[j].mass * a[7]["mass_scale"][j], rel=1e-12)
        assert sc.model.links[j].mass == pytest.approx(base.model.links[j].mass, rel=1e-12)  # the model is kept


def test_one_run_is_the_engine_with_its_supervisor(tmp_path):
    spec = sw.load_spec(tiny_spec(tmp_path, controllers=TWO, uncertainty=MILD, warmup=1.0))
    rows = [sw.run_one(spec, 0, c, keep_log=True) for c in spec.controllers]
    for r in rows:
        for k in [
            "run_id",
            "max_peak_deg",
            "fault_code",
            "end_state",
            "within_bounds",
            "payload_mass",
            "delay_cycles",
        ] + [
            f"{m}_{j}"
            for m in ("peak_deg", "rms_deg", "peak_tau_Nm", "chatter_Nm", "mass_scale", "friction_scale")
            for j in range(1, 7)
        ]:
            assert k in r, k
        log = r["_log"]
        e = np.degrees(np.abs(log["q"] - log["q_ref"])).max(axis=0)
        np.testing.assert_allclose([r[f"peak_deg_{j}"] for j in range(1, 7)], e, rtol=1e-12)
        assert r["end_state"] == "HOLDING" and r["fault_code"] == 0
        assert r["completed"]
    # the controllers really differ (the engine switched law and gains)
    assert rows[0]["max_peak_deg"] != rows[1]["max_peak_deg"]
    assert rows[0]["law"] == "ctpid" and rows[1]["law"] == "ctpid_vs"
    # a bound the run misses: within_bounds follows it
    tight = sw.load_spec(tiny_spec(tmp_path, controllers=ONE, name="tight.yaml", uncertainty=MILD, warmup=1.0))
    tight.bounds["peak_error_deg"] = [rows[1]["max_peak_deg"] / 2] * 6
    assert sw.run_one(tight, 0, tight.controllers[0])["within_bounds"] is False
    # a fault is recorded, not raised: a following-error limit below what the run reaches
    cfg = (
        (densort.data_path("engine/thesis.yaml"))
        .read_text()
        .replace("following_error_deg: 45", "following_error_deg: 0.01")
    )
    cf = tmp_path / "engine_tight.yaml"
    cf.write_text(
        cfg.replace(
            "scenario: scenarios/thesis.yaml", f"scenario: {densort.data_path('scenarios/thesis.yaml')}"
        ).replace("gains: gains/certified.yaml", f"gains: {densort.data_path('gains/certified.yaml')}")
    )
    tight.engine = str(cf)
    r = sw.run_one(tight, 0, spec.controllers[0])
    assert r["fault_code"] == 27 and r["end_state"] == "FAULT" and not r["within_bounds"]


# ---------------------------------------------------------------- Ray, replay, maps
@pytest.mark.process
def test_sweep_on_ray_then_replay_bit_for_bit_and_maps(tmp_path, capsys):
    from densort.cli import main

    spec_path = tiny_spec(tmp_path, n=3)
    out = tmp_path / "out"
    assert main(["sweep", str(spec_path), "--out", str(out), "--num-cpus", "1", "--no-progress"]) == 0
    t = sw.read_table(out / "results.parquet").to_pydict()
    assert sorted(t["run_id"]) == sorted(f"tiny.{k:05d}.{c}" for k in range(3) for c in ("ctpid", "vs_certified"))
    # maps: the figures and the summary, whose fractions are the table's
    for f in ("peak_error.png", "within_bounds.png", "sensitivity.png", "summary.md"):
        assert (out / f).stat().st_size > 0, f
    md = (out / "summary.md").read_text()
    for c in ("ctpid", "vs_certified"):
        ok = [w for w, cc in zip(t["within_bounds"], t["controller"]) if cc == c]
        assert f"| {c} | 3 | {sum(ok)} ({100 * sum(ok) / 3:.1f} %)" in md
    assert "tiny.0000" in md  # worst cases name run ids
    capsys.readouterr()
    rid = "tiny.00002.vs_certified"
    assert main(["sweep", "replay", rid, "--dir", str(out)]) == 0
    assert "replayed bit for bit" in capsys.readouterr().out
    r = sw.replay(rid, out)
    assert r["differences"] == [] and r["recorded"]["run_id"] == rid
    # the comparison can fail: another seed is another scenario
    sj = json.loads((out / "spec.json").read_text())
    sj["seed"] = 12
    (out / "spec.json").write_text(json.dumps(sj))
    assert main(["sweep", "replay", rid, "--dir", str(out)]) == 1
    assert "REPLAY DIFFERS" in capsys.readouterr().out
    with pytest.raises(ValueError, match="expected NAME.SCENARIO.CONTROLLER"):
        sw.parse_run_id("tiny-2")


def _descendants(pid: int):
    """Process ids under pid (from /proc: every process's parent)."""
    parent = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                parent[int(d.name)] = int(stat[stat.rindex(")") + 2 :].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        todo += kids
    return out


def _ray_task_workers():
    """Ray worker processes of the cluster this process started (the raylet is our
    child) that run a batch now: Ray titles a worker 'ray::run_batch' while it does."""
    busy = []
    for pid in _descendants(os.getpid()):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if cmd.startswith("ray::run_batch"):
            busy.append(pid)
    return busy


@pytest.mark.process
def test_a_killed_worker_loses_and_duplicates_no_run(tmp_path):
    """A real local Ray cluster of two workers, 240 runs; one worker is killed
    (SIGKILL) while it runs a batch: Ray retries the batch and the table holds
    every run exactly once."""
    import ray

    spec = sw.load_spec(tiny_spec(tmp_path, n=120, move=0.05, hold=0.02, warmup=0.02))
    assert spec.runs == 240
    killed = []

    def on_task_done(done, total):
        if killed or done < 2:
            return
        busy = _ray_task_workers()
        if busy:
            killed.append(busy[0])
            os.kill(busy[0], signal.SIGKILL)

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        res = sw.run_sweep(spec, tmp_path / "out", batch=4, progress=False, on_task_done=on_task_done)
    finally:
        ray.shutdown()
    assert killed, "no busy worker was found to kill"
    t = sw.read_table(res["table"]).to_pydict()
    ids = t["run_id"]
    # the killed worker is gone (it was running a batch when killed: Ray's title said so), and
    # the table below is complete, so its batch ran again on another worker
    assert not Path(f"/proc/{killed[0]}").exists() or "run_batch" not in Path(f"/proc/{killed[0]}/cmdline").read_text()
    expected = {spec.run_id(k, c["name"]) for k in range(120) for c in spec.controllers}
    assert len(ids) == 240 and set(ids) == expected
    assert res["rows"] == 240 and res["tasks"] == 60


# ---------------------------------------------------------------- robust tuning
def test_tuning_candidates_keep_their_certificate():
    from densort.design import lmi
    from densort.study import sweep_tune as st

    c = st.candidate(400.0, 40.0, 400.0, 2.0, 1.5, 0.1)
    assert c["certificate_ok"] and c["robust_ok"]
    g = c["gains"]
    # an independent re-check of (4.10) from the written numbers
    P = np.asarray(g["certificate"]["P"])
    A, B, _ = lmi.arm_error_system(g["pid"]["kp"], g["pid"]["kv"], g["pid"]["ki"])
    assert lmi.verify(P, B.T @ P, g["vs"]["alpha"], A, B, g["certificate"]["decay_rate"]).ok
    assert (np.asarray(g["vs"]["alpha"]) >= np.asarray(g["certificate"]["alpha_certified"])).all()
    # alpha below the certified one is refused, not written
    with pytest.raises(lmi.CertificateError, match="below the certified"):
        st.candidate(80.0, 80.0, 4.0, 0.5, 1.0, 0.1)  # this PID needs alpha >= 1.91 (gains/certified.yaml)
    # selection: >= 99 % within the bounds, then the least chatter; else the best fraction
    s = {
        "a": {"fraction": 1.0, "chatter_median": 0.02},
        "b": {"fraction": 0.995, "chatter_median": 0.01},
        "c": {"fraction": 0.9, "chatter_median": 0.001},
    }
    assert st.select(s) == ("b", True)
    assert st.select({"c": s["c"], "d": {"fraction": 0.95, "chatter_median": 0.5}}) == ("d", False)


@pytest.mark.process
def test_tune_runs_the_candidates_on_the_sweep_tasks(tmp_path):
    import ray

    from densort.design import lmi
    from densort.study import sweep_tune as st

    spec = sw.load_spec(tiny_spec(tmp_path, n=2, controllers=ONE))
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        r = st.tune(spec, tmp_path / "tune", n_candidates=2, progress=False)
    finally:
        ray.shutdown()
    assert len(r["kept"]) == 2 and r["best"] in {c["controller"]["name"] for c in r["kept"]}
    t = sw.read_table(tmp_path / "tune" / "results.parquet").to_pydict()
    assert len(t["run_id"]) == 4
    cf = lmi.read_certificate(r["gains_file"])
    assert lmi.verify(cf.P, cf.F, cf.alpha, cf.A, cf.B, cf.decay_rate).ok
    assert "Chosen:" in (tmp_path / "tune" / "candidates.md").read_text()


@pytest.mark.process
def test_sweep_joins_an_existing_cluster_by_address(tmp_path):
    """--address: the driver joins a running cluster (a head node started here, as
    `ray start --head` would on a lab's machine) instead of starting one."""
    import ray
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        spec = sw.load_spec(tiny_spec(tmp_path, n=2, controllers=ONE, move=0.05, hold=0.02, warmup=0.02))
        res = sw.run_sweep(spec, tmp_path / "out", address=cluster.address, progress=False)
        assert not ray.is_initialized()  # the sweep left the cluster, it did not own it
        assert res["rows"] == 2 and res["cpus"] == 1
        assert sorted(sw.read_table(res["table"]).column("run_id").to_pylist()) == [
            "tiny.00000.vs_certified",
            "tiny.00001.vs_certified",
        ]
    finally:
        if ray.is_initialized():
            ray.shutdown()
        cluster.shutdown()


def test_per_joint_search_space_is_parsed_and_checked(tmp_path):
    from densort.design import lmi
    from densort.study import sweep_tune as st

    sp = st.load_space("thesis_tune")  # the shipped space (data/sweeps/thesis_tune.yaml)
    knobs = [r["knob"] for r in sp["rounds"]]
    assert "beta_scale" in knobs and "pid" in knobs and sp["screen"] < sp["confirm"]
    pid = next(r for r in sp["rounds"] if r["knob"] == "pid")["options"]
    assert (80.0, 80.0, 4.0) in pid and all(len(o) == 3 for o in pid)
    # a per-joint knob changes only the joints named; delta is the arm's
    k = st._with(st.START, "pid", (400.0, 40.0, 2000.0), [4, 5])
    assert k["ki"].tolist() == [4.0] * 4 + [2000.0] * 2 and k["kp"][0] == 80.0
    k = st._with(k, "beta_scale", 6.0, [5])
    assert k["beta_scale"].tolist() == [2.0] * 5 + [6.0]
    c = st.build(k)
    b0 = np.asarray(lmi.read_certificate(densort.data_path("gains/certified.yaml")).beta)
    assert st.certified(c) and np.allclose(c["controller"]["vs"]["beta"], b0 * [2, 2, 2, 2, 2, 6])
    assert c["controller"]["pid"]["ki"][5] == 2000.0
    bad = tmp_path / "bad.yaml"
    bad.write_text("rounds:\n  - {knob: gamma, options: [1]}\n")
    with pytest.raises(ValueError, match="knob"):
        st.load_space(bad)
    bad.write_text("rounds:\n  - {knob: pid, options: [[10, 1, 50]]}\n")  # kp kv < ki: Routh (3.21) fails
    with pytest.raises(lmi.GainsError):
        st.load_space(bad)
    bad.write_text("start: {beta_scale: [1, 2]}\nrounds:\n  - {knob: beta_scale, options: [2]}\n")
    with pytest.raises(ValueError, match="start.beta_scale"):
        st.load_space(bad)


def test_per_joint_choice_takes_each_joints_own_best():
    from densort.study import sweep_tune as st

    def sc(fr, ch):
        return {"joint_fraction": fr, "joint_chatter": ch, "fraction": min(fr), "chatter_median": max(ch)}

    scores = {
        2.0: sc([1, 1, 1, 1, 0.9, 0.5], [0.1] * 6),
        6.0: sc([1, 1, 1, 1, 0.6, 0.98], [0.1] * 6),
        8.0: sc([1, 1, 1, 1, 0.9, 0.98], [0.1, 0.1, 0.1, 0.1, 0.05, 3.0]),
    }
    # joint 5: 2.0 and 8.0 tie on the fraction, 8.0 chatters less there; joint 6: 6.0 and 8.0 tie, 6.0 chatters less
    assert st.choose_per_joint(scores, [4, 5]) == {4: 8.0, 5: 6.0}


@pytest.mark.process
def test_the_search_never_runs_an_uncertified_candidate(tmp_path):
    """beta below the certified file's (beta_scale 0.5) no longer exceeds the robust bound
    |M_hat^-1 (tau - tau_hat)|: the search refuses it before anything runs."""
    import ray

    from densort.design import certified_vs, lmi
    from densort.study import sweep_tune as st

    assert not st.certified(st.build({**st.START, "beta_scale": [2, 2, 2, 2, 2, 0.5]}))
    p = tiny_spec(tmp_path, n=2, controllers=ONE, move=0.1, hold=0.1, warmup=0.05, uncertainty=MILD)
    p.write_text(
        p.read_text().replace("peak_error_deg: 2.5", "peak_error_deg: 1.0e-6")
    )  # every joint fails: every option is tried
    spec = sw.load_spec(p)
    space = {
        "start": dict(st.START),
        "rounds": [{"knob": "beta_scale", "options": [0.5, 3.0]}],
        "screen": 2,
        "confirm": 2,
        "keep": 2,
        "path": "inline",
    }
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        r = st.search(spec, space, tmp_path / "s", progress=False, log=lambda m: None)
    finally:
        ray.shutdown()
    refused = [c["controller"]["name"] for c in r["rejected"]]
    assert refused == ["pid80_80_4_a1_b0p5_d0p2"]
    ran = set()
    for f in (tmp_path / "s").glob("*/results.parquet"):
        ran |= set(sw.read_table(f).column("controller").to_pylist())
    assert ran == {"pid80_80_4_a1_b2_d0p2", "pid80_80_4_a1_b3_d0p2"}
    assert not r["met"]
    cf = lmi.read_certificate(r["gains_file"])
    assert lmi.verify(cf.P, cf.F, cf.alpha, cf.A, cf.B, cf.decay_rate).ok
    assert certified_vs.check_file(cf, samples=2000).ok


@pytest.mark.slow
def test_the_shipped_per_joint_gains_keep_their_certificate():
    """data/gains/tuned_thesis_per_joint.yaml (docs/sweeps.md): `densort lmi verify` passes it,
    and it is per joint (the wrist's beta and PID differ from the shoulder's)."""
    from densort.cli import main
    from densort.design import lmi

    path = densort.data_path("gains/tuned_thesis_per_joint.yaml")
    assert main(["lmi", "verify", str(path), "--samples", "3000"]) == 0
    cf = lmi.read_certificate(path)
    base = lmi.read_certificate(densort.data_path("gains/certified.yaml"))
    scale = np.asarray(cf.beta) / np.asarray(base.beta)
    assert scale.min() >= 1.0 and scale[5] > scale[0] and cf.ki[4] != cf.ki[0]
    spec = sw.load_spec(sw.spec_path("thesis"))
    assert "vs_tuned_joint" in [c["name"] for c in spec.controllers]


def test_the_specs_settling_band_is_the_one_measured():
    """bounds.settle_band_deg reaches the metrics (it was once set on a module global that
    metrics() never read, so every sweep measured 0.1°)."""
    t = np.arange(0, 3, 1e-3)
    q_ref = np.zeros((len(t), 6))
    q = q_ref.copy()
    q[(t > 1.0) & (t < 1.5), 0] = np.radians(0.3)  # outside 0.1° until 1.5 s, never outside 0.5°
    log = {"q": q, "q_ref": q_ref, "t": t, "tau_cmd": np.zeros_like(q)}
    windows = [(0.0, 1.0, 3.0)]
    assert sw.run_metrics(log, windows, {"settle_band_deg": 0.1}, 1e-3)["settling_s_1"] == 0.5
    assert sw.run_metrics(log, windows, {"settle_band_deg": 0.5}, 1e-3)["settling_s_1"] == 0.0
