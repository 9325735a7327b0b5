"""The dissertation's experiments as it ran them: the configuration
fields (half-step prediction, App. A's DH model in native angles), the
dissertation's data and nets, `densort experiment thesis-exact` and its
shipped figures and claims (docs/experiments.md, "As the dissertation ran
them"). The long runs are the command's; here: that its outputs exist, that they
come from this configuration and these networks, and short rows regenerated."""

import hashlib
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import densort
from densort import _core, nn
from densort.sim import settling_per_move
from densort.study import experiments as ex
from densort.study import thesis_exact as te
from densort.study.thesis_figures import THESIS_FIGURES
from engine_procs import need_netns

DOCS = Path(__file__).resolve().parents[2] / "docs"
SHIPPED = DOCS / "experiments" / "thesis_exact"
S = np.array([1, -1, -1, 1, -1, 1.0])


# ---------------------------------------------------------------- App. A in native angles
def test_app_a_in_native_angles_is_app_a_with_joints_2_3_5_reversed(rng, tmp_path):
    """vp6242_thesis_dh_native.yaml (direction -1 on joints 2, 3, 5) is App. A's table
    under q_toolbox = s q_native: the same flange pose, and torques that map by s."""
    tb = _core.Dynamics(densort.load_robot(densort.data_path("vp6242_thesis_dh.yaml")))
    nat = _core.Dynamics(
        densort.load_robot(densort.data_path("vp6242_thesis_dh_native.yaml"), densort.data_path("vp6242_drive.yaml"))
    )
    for _ in range(50):
        q, qd, qdd = rng.uniform(-2, 2, (3, 6))
        np.testing.assert_allclose(nat.forward_kinematics(q), tb.forward_kinematics(S * q), atol=1e-12)
        np.testing.assert_allclose(
            nat.inverse_dynamics(q, qd, qdd), S * tb.inverse_dynamics(S * q, S * qd, S * qdd), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(nat.mass_matrix(q), np.outer(S, S) * tb.mass_matrix(S * q), rtol=1e-12, atol=1e-12)
    # near the URDF's arm (App. A's a3, d4 differ by 13 mm; its base frame sits 0.155 m lower)
    urdf = densort.vp6242()
    for q in (np.radians([0, 0, 90, 0, 0, 0]), np.radians([30, 40, 100, 20, 30, 10])):
        p_u = densort.Dynamics(urdf).forward_kinematics(q)[:3, 3]
        p_a = nat.forward_kinematics(q)[:3, 3] + [0, 0, 0.155]
        assert np.linalg.norm(p_u - p_a) < 0.03, (p_u, p_a)
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        densort.data_path("vp6242_thesis_dh_native.yaml")
        .read_text()
        .replace("direction: -1, offset", "direction: 0.5, offset", 1)
    )
    with pytest.raises(ValueError, match=r"links\[1\]\.direction.*must be 1 or -1"):
        densort.load_robot(str(bad), densort.data_path("vp6242_drive.yaml"))


# ---------------------------------------------------------------- the half-step prediction, a config field
def _config(tmp_path, extra=""):
    d = densort.data_path
    cfg = tmp_path / "engine.yaml"
    cfg.write_text(
        textwrap.dedent(f"""
        scenario: {d("scenarios/exact.yaml")}
        gains: {d("gains/thesis.yaml")}
        controller: ctpid
        start_q_deg: [0, 0, 90, 0, 0, 0]
        schedule:
          - {{t: 0.1, q_deg: [45, 45, 135, 45, 45, 45], duration: 2.0}}
    """)
        + extra
    )
    return cfg


def _engine_log(cfg, seconds):
    """The engine in-process (densort.Engine, virtual clock): every status sample of `seconds`."""
    with densort.Engine(cfg) as eng:
        return eng.run(seconds).log()


def test_half_step_prediction_is_an_engine_config_field(tmp_path):
    """`half_step_prediction: false` in the engine config runs the textbook law (3.5)
    in the engine (densort.Engine, the same C++ Engine as densort-engine), as the
    Simulation does with it off; anything but a boolean is refused by name."""
    on = _engine_log(_config(tmp_path), 2.2)
    off = _engine_log(_config(tmp_path, "half_step_prediction: false\n"), 2.2)
    sc = _core.load_scenario(str(densort.data_path("scenarios/exact.yaml")))
    pid, vs, _ = _core.load_gains(str(densort.data_path("gains/thesis.yaml")))
    sim = _core.Simulation(sc, _core.ControllerKind.CTPID, pid, vs)
    sim.half_step_prediction = False
    q0 = np.radians([0, 0, 90, 0, 0, 0])
    sim.reset(q0, q0)
    ref = sim.run([(0.1, np.radians([45, 45, 135, 45, 45, 45]), 2.0)], 2.2)
    k = len(ref["t"])  # the engine logs cycle 0 too: one sample more
    assert k == 2200 and np.array_equal(off["cycle"][:k], np.arange(k))
    np.testing.assert_array_equal(off["tau_cmd"][:k], ref["tau_cmd"])
    # the exact scenario's 2 s move: 0.00038 deg with the prediction, 0.0107 deg without (docs/experiments.md)
    peak = {n: np.degrees(np.abs(L["q"] - L["q_ref"])).max() for n, L in (("on", on), ("off", off))}
    assert peak["on"] < 0.0005 and peak["off"] > 0.008, peak
    with pytest.raises(ValueError, match="half_step_prediction.*expected true or false"):
        _core.check_engine_config(str(_config(tmp_path, "half_step_prediction: maybe\n")))


@pytest.mark.process
@need_netns
def test_the_engine_process_runs_the_textbook_law_when_its_config_says_so(procs, tmp_path):
    """densort-engine (virtual clock) with half_step_prediction: false is bit-identical
    to the same config in-process, and not to the default."""
    from densort.link.logs import read_log

    cfg = _config(tmp_path, "half_step_prediction: false\n")
    log_path = tmp_path / "off.lcmlog"
    logger = procs.logger(log_path)
    eng = procs.engine(cfg, clock="virtual", duration=0.8, extra=["--max-rate", "2000"], quiet=False)
    assert eng.wait(60) == 0
    procs.stop_logger(logger)
    st = read_log(log_path)["DENSORT_STATUS"]
    cyc = st["cycle"]
    ref = _engine_log(cfg, 0.8 - 1e-3)
    assert len(ref["cycle"]) == 800 and len(cyc) >= 0.97 * 800 and cyc.max() == 799
    np.testing.assert_array_equal(st["tau_cmd"], ref["tau_cmd"][cyc])
    default = _engine_log(_config(tmp_path), 0.8 - 1e-3)
    assert not np.array_equal(st["tau_cmd"], default["tau_cmd"][cyc])


@pytest.mark.slow
def test_experiment_cli_sets_the_half_step_prediction(tmp_path):
    from densort.cli import main

    assert main(["experiment", "ctpid_2s", "--half-step", "off", "--no-figures", "--out", str(tmp_path)]) == 0
    md = (tmp_path / "thesis" / "metrics.md").read_text()
    assert "half-step prediction off" in md
    off = ex.read_metrics_csv(tmp_path / "thesis" / "metrics.csv")["ctpid_2s"]
    on = ex.run_experiment("ctpid_2s")["metrics"]
    assert any(abs(a["peak_deg"] - b["peak_deg"]) > 1e-4 for a, b in zip(off, on))


@pytest.mark.slow
def test_experiment_cli_offers_the_printed_beta_beside_the_sized_one(tmp_path):
    """§7.2's beta as printed ([2, 20, 20, 2, 6.67, 4] N m) or sized above the measured
    torque error (beta_1 raised, docs/experiments.md): both selectable; the printed one
    also keeps the 2 s peak bound (2.5°; measured 1.92° at worst)."""
    from densort.cli import main

    assert main(["experiment", "ctpid_vs_thesis_2s", "--beta", "printed", "--no-figures", "--out", str(tmp_path)]) == 0
    assert "the printed beta" in (tmp_path / "thesis" / "metrics.md").read_text()
    printed = ex.read_metrics_csv(tmp_path / "thesis" / "metrics.csv")["ctpid_vs_thesis_2s"]
    sized = ex.run_experiment("ctpid_vs_thesis_2s", beta=ex.size_beta("thesis")["beta"])
    assert not np.allclose(sized["vs_beta"], [2, 20, 20, 2, 6.67, 4])
    assert max(r["peak_deg"] for r in printed) < 2.5
    assert any(abs(a["peak_deg"] - b["peak_deg"]) > 1e-3 for a, b in zip(printed, sized["metrics"]))
    with pytest.raises(SystemExit):
        main(["experiment", "ctpid_vs_thesis_2s", "--beta", "guessed"])


# ---------------------------------------------------------------- App. B in the loop
def test_a_resent_identical_target_changes_nothing_in_the_loop():
    """App. B: a new trajectory starts only when the target changes. In the 1 kHz loop
    (ControlCycle, as the engine runs it) re-sending the same target mid-move leaves
    every cycle as it was; a changed target does not."""
    sc = _core.load_scenario(str(densort.data_path("scenarios/thesis.yaml")))
    pid, vs, _ = _core.load_gains(str(densort.data_path("gains/certified.yaml")))
    q0, q1 = np.radians([0, 0, 90, 0, 0, 0]), np.radians([45, 45, 135, 45, 45, 45])

    def run(setpoints):
        sim = _core.Simulation(sc, _core.ControllerKind.CTPID_VS, pid, vs)
        sim.reset(q0, q0)
        return sim.run(setpoints, 3.0)

    once = run([(0.2, q1, 2.0)])
    again = run([(0.2, q1, 2.0), (1.2, q1, 2.0)])
    for k in ("q_ref", "qd_ref", "q", "tau_cmd"):
        np.testing.assert_array_equal(once[k], again[k], err_msg=k)
    moved = run([(0.2, q1, 2.0), (1.2, q1 + 0.01, 2.0)])
    assert np.abs(moved["q_ref"] - once["q_ref"]).max() > 1e-3
    assert np.all(np.abs(once["q_ref"][-1] - q1) < 1e-12)  # the move ended at 2.2 s, not 1 s after the resend


def test_a_resent_identical_target_changes_nothing_in_the_engine():
    """App. B through the engine's request path (densort.Engine: gate, validation,
    the 1 kHz loop): a setpoint re-sent with the same target 1 s into a 2 s move is
    accepted and changes no cycle, so the move ends 2 s after it began, not 2 s after
    the resend; a changed target restarts it (C²: the reference's velocity is continuous)."""
    q1 = [45, 45, 135, 45, 45, 45]

    def run(second):
        with densort.Engine("engine/thesis.yaml") as eng:
            eng.run(0.1)
            eng.move(q1, 2.0, degrees=True, wait=False)
            eng.run(1.0)
            if second is not None:
                eng.move(second, 2.0, degrees=True, wait=False)
            eng.run(2.5)
            return eng.log()

    once, again, moved = run(None), run(q1), run([40, 45, 135, 45, 45, 45])
    n = min(len(once["cycle"]), len(again["cycle"]))  # the request's reply runs a cycle or two more
    assert n > 3500 and np.array_equal(once["cycle"][:n], again["cycle"][:n])
    for k in ("q_ref", "qd_ref", "q", "tau_cmd", "moving"):
        np.testing.assert_array_equal(once[k][:n], again[k][:n], err_msg=k)
    t = again["cycle"] * 1e-3
    end = t[np.flatnonzero(again["moving"])[-1]]
    assert 2.0 < end < 2.2, end  # the move began at 0.1 s: its end, not 3.1 s
    assert np.abs(np.degrees(again["q_ref"][-1]) - q1).max() < 1e-9
    assert t[np.flatnonzero(moved["moving"])[-1]] > 3.0  # a changed target is a new move
    assert np.abs(np.diff(moved["qd_ref"], axis=0)).max() < 0.01  # rad/s per cycle: no velocity step at the restart


# ---------------------------------------------------------------- the dissertation's data and nets
@pytest.fixture(scope="module")
def sweep():
    return nn.collect_sweep("thesis")


def test_sweep_is_the_dissertations(sweep):
    """§7.3.1: one ~18 s sweep from [-150, -65, -38, -160, 100, -160]° to [150, 100, -140,
    160, 100, 160]° (toolbox angles; native = s x toolbox), joint 5 held, at 1 kHz."""
    n = len(sweep["q"])
    assert 17000 < n <= 18000 and np.all(sweep["split"] == 0)
    meta = json.loads(sweep["meta"])
    assert meta["runs"] == ["thesis_sweep"] and meta["stride"] == 1
    q = np.degrees(sweep["q"])
    want_from = np.clip(S * nn.SWEEP_FROM_DEG, np.degrees(nn._limits(2.0)[0]), np.degrees(nn._limits(2.0)[1]))
    np.testing.assert_allclose(q[0], want_from, atol=1.0)
    assert np.ptp(q[:, 4]) < 2.0  # joint 5 stays (at 100° toolbox, -100° native)
    assert np.ptp(q[:, 0]) > 290 and np.ptp(q[:, 2]) > 95


def test_shipped_dissertation_nets_reach_its_r_on_its_sweep(sweep):
    """Pooled training R (over each net's three outputs, as the dissertation reports it),
    through the C++ inference, on the sweep collected afresh: the Levenberg-Marquardt nets
    within 0.005 of the reported 0.9899 and 0.9990 or above; every net's R equal to what its
    weight file recorded at training time, and to the shipped claims table's."""
    shipped = json.loads((SHIPPED / "claims.json").read_text())
    for method, file in (("lm", "nn/thesis_lm.json"), ("gd", "nn/thesis_gd.json")):
        w = json.loads(densort.data_path(file).read_text())
        assert w["architecture"] == "thesis" and w["method"] == method
        fit = te.network_fit(densort.data_path(file), sweep)
        for i, net in enumerate(w["networks"]):
            assert fit["pooled"][i] == pytest.approx(net["training"]["pooled_R_train"], abs=1e-4)
            assert fit["pooled"][i] == pytest.approx(shipped["networks"][method]["pooled"][i], abs=1e-4)
        if method == "lm":
            assert fit["pooled"][0] >= 0.9899 - 0.005 and fit["pooled"][1] >= 0.9990 - 0.005, fit["pooled"]


def test_docs_nn_reports_the_nets_as_the_run_measured_them():
    """docs/nn.md's table of the dissertation's nets gives the pooled R (training sweep
    and reversed sweep) that `densort experiment thesis-exact` measured and recorded."""
    import re

    nets = json.loads((SHIPPED / "claims.json").read_text())["networks"]
    doc = (DOCS / "nn.md").read_text()
    for label, key in (("pooled R on its training data", None), ("pooled R on the reversed sweep", "held_out")):
        for i in (0, 1):
            row = re.search(rf"^\| net {i + 1}(?: \([^|]*\))?, {label} \| [^|]+\|([^|]+)\|([^|]+)\|", doc, flags=re.M)
            assert row, (label, i)
            for cell, method in zip(row.groups(), ("gd", "lm")):
                rec = nets[method] if key is None else nets[method][key]
                assert float(cell.split()[0]) == pytest.approx(rec["pooled"][i], abs=6e-6), (label, i, method)


@pytest.mark.slow
def test_levenberg_marquardt_and_gradient_descent_train_the_dissertations_nets(sweep, tmp_path):
    """Both methods on a tenth of the sweep: LM lowers the error every epoch it takes
    (trainlm's schedule) and beats a few hundred GD epochs; both export for C++."""
    small = {k: (v[::10] if isinstance(v, np.ndarray) and v.ndim else v) for k, v in sweep.items()}
    lm = nn.train(small, "thesis", epochs=8, method="lm", quiet=True)
    gd = nn.train(small, "thesis", epochs=200, method="gd", quiet=True)
    for w in (lm, gd):
        nn.export(w, tmp_path / "w.json")
        X = np.concatenate([small["q"], small["qd"], small["qdd"]], axis=1)[:200]
        np.testing.assert_allclose(
            _core.NeuralInverseModel(str(tmp_path / "w.json")).tau_batch(X),
            nn.torch_reference(w, X[:, :6], X[:, 6:12], X[:, 12:]),
            rtol=1e-9,
            atol=1e-9,
        )
    for net_lm, net_gd in zip(lm["networks"], gd["networks"]):
        h = np.array(net_lm["training"]["R_history"])
        assert h[-1, 1] > h[0, 1] + 0.1
        assert net_lm["training"]["pooled_R_train"] > net_gd["training"]["pooled_R_train"]
    with pytest.raises(ValueError, match="unknown training method 'sgd'"):
        nn.train(small, "thesis", epochs=1, method="sgd", quiet=True)


@pytest.mark.process
def test_cli_collects_the_sweep_and_runs_nn_vs_with_any_network(tmp_path):
    exe = str(Path(sys.executable).with_name("densort"))
    run = lambda *a: subprocess.run([exe, *a], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    r = run("nn", "collect", "--sweep", "-o", "s.npz")
    assert r.returncode == 0 and "train 17" in r.stdout, r.stderr
    net = str(densort.data_path("nn/thesis_lm.json"))
    r = run("experiment", "nn_vs", "--network", net, "--no-figures", "--out", "o")
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "o" / "thesis" / "metrics.md").read_text()
    assert f"network {net}" in md and "### nn_vs_2s" in md and "### nn_vs_10s" in md
    r = run("experiment", "nn_vs", "--network", "missing.json")
    assert r.returncode == 2 and "missing.json: no such file" in r.stderr


# ---------------------------------------------------------------- `densort experiment thesis-exact`
def test_configuration_names_every_setting_and_refuses_unknown_ones(tmp_path):
    cfg = te.load_config()
    r = cfg["runs"]["fig7_2"]
    assert (r.half_step_prediction, r.boundary_layer, r.beta, r.scenario) == (False, 1e-13, "printed", "thesis_dh")
    assert (r.t_move, r.move_s, r.hold_s, r.record_s) == (5.0, 2.0, 11.0, 40.0)
    assert cfg["runs"]["fig7_3"].record_s == 80.0 and cfg["settle_band_deg"] == 0.9
    bad = tmp_path / "bad.yaml"
    bad.write_text(cfg["text"].replace("    controller: ctpid\n", "    controller: ctpid\n    hold_seconds: 3\n", 1))
    with pytest.raises(ValueError, match=r"runs.fig7_2: unknown key\(s\) \['hold_seconds'\]"):
        te.load_config(bad)


def test_every_figure_of_chapters_3_and_7_is_shipped_and_listed():
    """`densort experiment thesis-exact` wrote one file per figure of the dissertation's
    chapters 3 and 7; each is a PNG with content, listed in claims.json and named in
    docs/experiments.md."""
    shipped = json.loads((SHIPPED / "claims.json").read_text())
    doc = (DOCS / "experiments.md").read_text()
    assert sorted(shipped["figures"], key=lambda f: [int(x) for x in f.split(".")]) == THESIS_FIGURES
    for fig in THESIS_FIGURES:
        name = shipped["figures"][fig][0]
        data = (SHIPPED / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name
        assert f"experiments/thesis_exact/{name}" in doc, name


def test_shipped_claims_come_from_this_configuration_and_these_networks():
    """The provenance the run recorded: the configuration's and the networks' SHA-256
    are those of the files here; every claim has a verdict and a reason; and
    docs/experiments.md carries the generated claims table exactly as generated."""
    shipped = json.loads((SHIPPED / "claims.json").read_text())
    prov = shipped["provenance"]
    cfg = te.load_config()
    assert prov["config_sha256"] == hashlib.sha256(cfg["text"].encode()).hexdigest()
    for name, sha in {**prov["networks_sha256"], **prov["run_networks_sha256"]}.items():
        path = densort.data_path(cfg["networks"][name]) if name in ("gd", "lm") else densort.data_path(name)
        assert hashlib.sha256(path.read_bytes()).hexdigest() == sha, name
    ids = [c.id for c in te._claims(0.9, [0.9899, 0.999])]
    for rows in (shipped["claims"], shipped["variant_claims"]):
        assert [r["id"] for r in rows] == ids
        for r in rows:
            assert r["verdict"] in (te.AGREES, te.DIFFERS, te.REFUTED, te.NOT_RUN) and r["reason"] and r["measured"]
    assert {r["verdict"] for r in shipped["claims"]} >= {te.AGREES, te.DIFFERS}
    assert (SHIPPED / "claims.md").read_text() == te.claims_markdown(shipped)
    # docs/experiments.md carries the generated table, as generated (--sync-doc)
    assert te.doc_block((DOCS / "experiments.md").read_text()) == te.claims_table(shipped)


@pytest.fixture(scope="module")
def short_rows():
    """Three runs of the configuration regenerated: the open loop (10 s), Fig. 7.2 (40 s
    record, CT + PID) and Fig. 7.5 (30 s, the dissertation's VS law at delta = 1e-13)."""
    cfg = te.load_config()
    out = {}
    for name in ("fig3_open_loop", "fig7_2", "fig7_5"):
        r = cfg["runs"][name]
        pid, _ = te._gains(r)
        out[name] = te.measure(te.simulate_run(r), cfg["settle_band_deg"], r.scenario, r.controller, None, pid)
    return out


@pytest.mark.slow
def test_regenerated_rows_match_the_shipped_table(short_rows):
    """Peaks, settling and steady errors of the regenerated runs equal the shipped
    metrics.csv within experiments.TOLERANCE (Fig. 7.5 chatters: TOLERANCE_CHATTERING,
    settling not compared), and the claims that rest on them get the shipped verdicts."""
    shipped = te.read_metrics_csv(SHIPPED / "metrics.csv")["thesis-exact"]
    for name, m in short_rows.items():
        chat = name == "fig7_5"
        tol_peak = (ex.TOLERANCE_CHATTERING if chat else ex.TOLERANCE)["peak_deg"]
        for j, row in enumerate(shipped[name]):
            rel, ab = tol_peak
            assert abs(m["peak_deg"][j] - row["peak_deg"]) <= ab + rel * abs(row["peak_deg"]), (name, j)
            if not chat and m["settling_s"]:
                want = row["settling_back_s"]
                got = m["settling_s"][-1][j]
                assert (np.isinf(want) and np.isinf(got)) or abs(got - want) <= ex.TOLERANCE["settling_s"][1], (name, j)
    runs = {k: short_rows[v] for k, v in te.EXACT_KEYS.items() if v in short_rows}
    fresh = {r["id"]: r["verdict"] for r in te.evaluate_claims(runs, 0.9, [0.9899, 0.999])}
    shipped_v = {r["id"]: r["verdict"] for r in json.loads((SHIPPED / "claims.json").read_text())["claims"]}
    compared = [k for k, v in fresh.items() if v != te.NOT_RUN]
    assert {"3.2-grow", "3.2-60", "7.1-best13", "7.1-settle", "7.2-peaks", "7.2-settle", "7.2-better"} <= set(compared)
    assert {k: fresh[k] for k in compared} == {k: shipped_v[k] for k in compared}


def test_docs_results_table_is_the_shipped_metrics():
    """Every row of docs/experiments.md's table of densort's variant names its run and
    gives the peaks of the shipped metrics.csv (which a fresh run reproduces,
    test_control.py), to the two decimals printed."""
    import re

    shipped = ex.read_metrics_csv(DOCS / "experiments" / "thesis" / "metrics.csv")
    doc = (DOCS / "experiments.md").read_text()
    rows = re.findall(r"^\| `(\w+)`[^|]*\| ([^|]+)\|", doc, flags=re.M)
    names = {name for name, _ in rows}
    assert names == set(ex.EXPERIMENTS), names ^ set(ex.EXPERIMENTS)
    for name, cell in rows:
        peaks = [float(x) for x in re.findall(r"-?\d+\.\d+", cell)[:6]]
        want = [r["peak_deg"] for r in shipped[name]]
        np.testing.assert_allclose(peaks, want, atol=0.0051, err_msg=name)


@pytest.mark.slow
def test_settling_with_the_dissertations_band():
    """§7.2 (Fig. 7.5): settling below 2.5 s. The dissertation states no band; the claims
    use 2 % of the 45° step (0.9°, the criterion of the textbooks it cites). The band
    decides the verdict: densort's certified law settles in 2.5 s at 0.9° and at 0.1°
    (measured 0.0 and 1.86 s at worst); the dissertation's law at delta = 0.2 at 0.9°
    (0.0 s) but not at 0.1° (up to 3.48 s)."""
    beta = ex.size_beta("thesis")["beta"]
    worst = {}
    for name in ("ctpid_vs_2s", "ctpid_vs_thesis_2s"):
        log = ex.run_experiment(name, beta=beta if "thesis" in name else None)["log"]
        for band in (0.9, 0.1):
            worst[name, band] = max(float(np.max(s)) for s in settling_per_move(log, band))
    assert worst["ctpid_vs_2s", 0.9] < 2.5 and worst["ctpid_vs_2s", 0.1] < 2.5, worst
    assert worst["ctpid_vs_thesis_2s", 0.9] < 2.5 < worst["ctpid_vs_thesis_2s", 0.1], worst
