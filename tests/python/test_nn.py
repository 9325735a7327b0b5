"""Neural-network inverse dynamics: weight files, C++ inference vs
torch, data, training reproducibility, NN + VS in the thesis scenario."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import densort
from densort import _core, nn
from densort.sim import scenario_path
from densort.study import experiments as ex


def _random_weights(rng, acts=("tanh", "radbas", "satlins", "relu", "linear")):
    feats = ["q", "qd", "qdd", "sin_q", "cos_q"]
    nets = []
    for outs in ([0, 1, 2], [3, 4, 5]):
        inputs = [[feats[k % 5], int(j)] for k, j in enumerate(rng.integers(0, 6, 10))]
        sizes = [len(inputs), 7, 5, len(outs)]
        layers = [
            {
                "weight": rng.normal(0, 0.7, (b, a)).tolist(),
                "bias": rng.normal(0, 0.3, b).tolist(),
                "activation": acts[(i + outs[0]) % len(acts)],
            }
            for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:]))
        ]
        nets.append(
            {
                "inputs": inputs,
                "input_offset": rng.normal(0, 0.1, len(inputs)).tolist(),
                "input_scale": rng.uniform(0.5, 2, len(inputs)).tolist(),
                "layers": layers,
                "outputs": outs,
                "output_scale": rng.uniform(1, 10, 3).tolist(),
                "output_offset": rng.normal(0, 1, 3).tolist(),
            }
        )
    return {"format": "densort-nn", "version": 1, "dof": 6, "networks": nets}


def _assert_cpp_matches_torch(w, path, X):
    """Export w, evaluate it in C++ and in torch (float64) on X = [q, qd, qdd]: <= 1e-9 relative."""
    nn.export(w, path)
    cpp = _core.NeuralInverseModel(str(path)).tau_batch(X)
    ref = nn.torch_reference(w, X[:, :6], X[:, 6:12], X[:, 12:])
    assert np.abs(cpp - ref).max() <= 1e-9 * max(1.0, np.abs(ref).max())


@pytest.mark.slow
def test_cpp_inference_matches_torch_in_float64(tmp_path):
    rng = np.random.default_rng(4)
    for trial in range(5):
        w = _random_weights(rng)
        _assert_cpp_matches_torch(w, tmp_path / f"w{trial}.json", rng.uniform(-3, 3, (500, 18)))


def _random_rigid(rng, last_zero=False):
    P = 21
    sizes = [12, 9, P + 6 * P + 6]
    layers = [
        {
            "weight": (0 if (last_zero and i == 1) else 1) * rng.normal(0, 0.5, (b, a)),
            "bias": rng.normal(0, 0.3, b),
            "activation": ["tanh", "linear"][i],
        }
        for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:]))
    ]
    layers = [{k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in L.items()} for L in layers]
    net = {
        "inputs": [["sin_q", j] for j in range(6)] + [["cos_q", j] for j in range(6)],
        "input_offset": rng.normal(0, 0.1, 12).tolist(),
        "input_scale": rng.uniform(0.5, 2, 12).tolist(),
        "layers": layers,
        "outputs": list(range(6)),
        "output_scale": rng.uniform(1, 5, 6).tolist(),
        "output_offset": rng.normal(0, 1, 6).tolist(),
        "head": {
            "type": "rigid_body",
            "qd_scale": rng.uniform(0.5, 2, 6).tolist(),
            "mass_scale": rng.uniform(0.05, 2, 6).tolist(),
            "viscous": rng.normal(0, 1, 6).tolist(),
            "coulomb": rng.normal(0, 1, (6, 3)).tolist(),
            "coulomb_velocity": [0.005, 0.02, 0.1],
        },
    }
    return {"format": "densort-nn", "version": 2, "dof": 6, "networks": [net]}


@pytest.mark.slow
def test_rigid_body_head_matches_torch_and_the_textbook_sum(tmp_path):
    rng = np.random.default_rng(8)
    for trial in range(3):
        w = _random_rigid(rng)
        _assert_cpp_matches_torch(w, tmp_path / f"r{trial}.json", rng.uniform(-3, 3, (400, 18)))
    # A constant head (last layer weights 0): tau must be the plain sum
    # (D S D) qdd + s (sum_{j<=k} C_ijk v_j qd_j v_k qd_k + g) + o + b qd + sum_c f tanh(qd / w),
    # written out here with loops, independently of both implementations.
    w = _random_rigid(rng, last_zero=True)
    net, H = w["networks"][0], w["networks"][0]["head"]
    y = np.array(net["layers"][1]["bias"])
    M = np.zeros((6, 6))
    for i in range(6):
        for j in range(i + 1):
            M[i, j] = M[j, i] = y[i * (i + 1) // 2 + j]
    C = y[21 : 21 + 126].reshape(6, 21)
    g = y[-6:]
    p = tmp_path / "const.json"
    nn.export(w, p)
    X = rng.uniform(-2, 2, (50, 18))
    cpp = _core.NeuralInverseModel(str(p)).tau_batch(X)
    for r in range(50):
        qd, qdd = X[r, 6:12], X[r, 12:]
        d, v = np.array(H["mass_scale"]), qd * np.array(H["qd_scale"])
        Mphys = d[:, None] * M * d[None, :]
        for i in range(6):
            c = sum(C[i, pi] * v[j] * v[k] for pi, (j, k) in enumerate((j, k) for j in range(6) for k in range(j, 6)))
            t = Mphys[i] @ qdd + net["output_scale"][i] * (c + g[i]) + net["output_offset"][i] + H["viscous"][i] * qd[i]
            t += sum(H["coulomb"][i][cc] * np.tanh(qd[i] / wv) for cc, wv in enumerate(H["coulomb_velocity"]))
            assert abs(cpp[r, i] - t) <= 1e-9 * max(1.0, abs(t))


def test_rigid_body_head_mass_matrix_is_symmetric(tmp_path):
    """tau(qdd = e_j) - tau(0) is column j of M(q): the head must give M = M^T
    (an inertia matrix is symmetric; version 1 scaled it per row, which is not)."""
    rng = np.random.default_rng(11)
    w = _random_rigid(rng)
    p = tmp_path / "r.json"
    nn.export(w, p)
    m = _core.NeuralInverseModel(str(p))
    q, qd = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6)
    X = np.array([np.concatenate([q, qd, e]) for e in np.vstack([np.zeros(6), np.eye(6)])])
    t = m.tau_batch(X)
    M = (t[1:] - t[0]).T
    assert np.abs(M).max() > 1e-3 and np.abs(M - M.T).max() <= 1e-9 * np.abs(M).max()


def test_version_1_rigid_body_heads_are_refused_with_the_reason(tmp_path):
    w = _random_rigid(np.random.default_rng(12))
    w["version"] = 1
    p = tmp_path / "v1.json"
    nn.export(w, p)
    with pytest.raises(ValueError, match="version-1 rigid_body heads are not read"):
        _core.NeuralInverseModel(str(p))


def test_rigid_body_head_refuses_a_wrong_size(tmp_path):
    w = _random_rigid(np.random.default_rng(9))
    w["networks"][0]["layers"][1]["weight"].pop()
    w["networks"][0]["layers"][1]["bias"].pop()
    p = tmp_path / "bad.json"
    nn.export(w, p)
    with pytest.raises(ValueError, match="a rigid_body head needs 153 outputs"):
        _core.NeuralInverseModel(str(p))


@pytest.mark.slow
def test_shipped_networks_load_and_match_torch():
    rng = np.random.default_rng(5)
    for name in ("default", "general", "mlp", "thesis"):
        path = densort.data_path(f"nn/{name}.json")
        w = json.loads(path.read_text())
        X = rng.uniform(-1, 1, (200, 18))
        cpp = _core.NeuralInverseModel(str(path)).tau_batch(X)
        ref = nn.torch_reference(w, X[:, :6], X[:, 6:12], X[:, 12:])
        np.testing.assert_allclose(cpp, ref, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(
    "mutate,message",
    [
        (lambda w: w.update(version=3), "unsupported version 3"),
        (lambda w: w.update(dof=5), "the network is for 5 joints"),
        (lambda w: w["networks"][0]["layers"][0].update(activation="sigmoidish"), "unknown activation 'sigmoidish'"),
        (lambda w: w["networks"][0]["layers"][1]["weight"][0].append(1.0), r"layers\[1\].weight\[0\]"),
        (lambda w: w["networks"][1].update(outputs=[2, 4, 5]), "joint 2 is predicted by two networks"),
        (lambda w: w["networks"][0]["inputs"].__setitem__(0, ["q", 9]), "joint index out of range"),
        (
            lambda w: w["networks"][0]["layers"][0]["bias"].__setitem__(0, float("nan")),
            "malformed JSON",
        ),  # NaN is not JSON
        (
            lambda w: w["networks"][0]["layers"][0]["bias"].__setitem__(0, "1.0"),
            r"layers\[0\].bias\[0\]': expected a number",
        ),
        (lambda w: w["networks"][0].update(outputs=[0.5]), r"outputs\[0\]': expected an integer"),
    ],
)
def test_bad_weight_files_are_refused_naming_the_field(tmp_path, mutate, message):
    w = _random_weights(np.random.default_rng(1))
    mutate(w)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(w))
    with pytest.raises(ValueError, match=message):
        _core.NeuralInverseModel(str(p))


def test_weight_files_are_strict_json(tmp_path):
    """Read with nlohmann-json (docs/nn.md): a key written twice, a value out of a
    double's range, YAML and comments are refused, naming the file and the cause."""
    text = densort.data_path("nn/default.json").read_text()
    cases = {
        "dup.json": (text.replace('"dof":', '"dof": 6, "dof":', 1), "field 'dof': written twice"),
        "huge.json": (text.replace('"networks":', '"x": 1e999, "networks":', 1), "malformed JSON: .*number overflow"),
        "yaml.json": ("format: densort-nn\nversion: 2\n", "malformed JSON"),
        "comment.json": ("// a comment\n" + text, "malformed JSON"),
    }
    for name, (body, message) in cases.items():
        p = tmp_path / name
        p.write_text(body)
        with pytest.raises(ValueError, match=message):
            _core.NeuralInverseModel(str(p))


def test_unreadable_weight_files(tmp_path):
    with pytest.raises(ValueError, match="cannot open"):
        _core.NeuralInverseModel(str(tmp_path / "missing.json"))
    p = tmp_path / "trunc.json"
    p.write_text(densort.data_path("nn/default.json").read_text()[:5000])
    with pytest.raises(ValueError, match="trunc.json"):
        _core.NeuralInverseModel(str(p))


@pytest.fixture(scope="module")
def tiny_data():
    return nn.collect("thesis", seconds_random=12.0, seconds_multisine=6.0, seed=3, stride=8)


@pytest.mark.slow
def test_dataset_fields_splits_and_round_trip(tiny_data, tmp_path):
    d = tiny_data
    n = len(d["split"])
    assert n > 1000 and set(np.unique(d["split"])) == {0, 1, 2}
    for k in ("q", "qd", "qd_est", "qdd", "tau"):
        assert d[k].shape == (n, 6) and np.isfinite(d[k]).all()
    p = tmp_path / "d.npz"
    nn.save_dataset(p, d)
    back = nn.load_dataset(p)
    np.testing.assert_array_equal(back["tau"], d["tau"])
    assert back["meta"]["format"] == "densort-nn-data"
    (tmp_path / "broken.npz").write_bytes(p.read_bytes()[:200])
    with pytest.raises(ValueError, match="broken.npz"):
        nn.load_dataset(tmp_path / "broken.npz")


@pytest.mark.slow
def test_training_is_reproducible(tiny_data, tmp_path):
    a = nn.train(tiny_data, "default", seed=7, epochs=2, quiet=True)
    b = nn.train(tiny_data, "default", seed=7, epochs=2, quiet=True)
    assert a["networks"][0]["layers"][0]["weight"] == b["networks"][0]["layers"][0]["weight"]
    t = nn.train(tiny_data, "thesis", seed=0, epochs=20, quiet=True)
    assert [len(n["layers"]) for n in t["networks"]] == [3, 3]
    assert [l["activation"] for l in t["networks"][1]["layers"]] == ["linear", "radbas", "satlins"]
    nn.export(t, tmp_path / "t.json")
    r = nn.evaluate(tmp_path / "t.json", tiny_data)
    assert r["R"].shape == (6,) and np.isfinite(r["rms"]).all()
    # the rigid-body-head net: reproducible, exported, read by C++ equal to torch
    r1 = nn.train(tiny_data, "rigid", seed=3, epochs=2, quiet=True, width=16)
    r2 = nn.train(tiny_data, "rigid", seed=3, epochs=2, quiet=True, width=16)
    assert r1["networks"][0]["head"] == r2["networks"][0]["head"]
    assert r1["networks"][0]["layers"][2]["weight"] == r2["networks"][0]["layers"][2]["weight"]
    nn.export(r1, tmp_path / "r.json")
    X = np.concatenate([tiny_data["q"], tiny_data["qd"], tiny_data["qdd"]], axis=1)[:300]
    cpp = _core.NeuralInverseModel(str(tmp_path / "r.json")).tau_batch(X)
    np.testing.assert_allclose(cpp, nn.torch_reference(r1, X[:, :6], X[:, 6:12], X[:, 12:]), rtol=1e-9, atol=1e-9)


@pytest.mark.slow
def test_shipped_default_reaches_r_0999_on_every_joint_on_held_out_data():
    """The target, through the C++ inference, on data none of the shipped
    nets saw (nn.collect with seed 1; they were trained on seeds 0, 2, 3, 4), drawn
    like their training data: the legacy excitation (before the limit-keeping excitation, which made
    nn.collect keep every limit; docs/nn.md has the shipped net on that data)."""
    held = nn.collect(seed=1, legacy=True)
    r = nn.evaluate(densort.data_path("nn/default.json"), held, split=None)
    assert r["samples"] > 50000
    assert (r["R"] >= 0.999).all(), r["R"]
    # and far better than the dissertation's nets on the same data
    t = nn.evaluate(densort.data_path("nn/thesis.json"), held, split=None)
    assert (r["rms"] < 0.25 * t["rms"]).all(), (r["rms"], t["rms"])


@pytest.mark.slow
def test_rigid_net_ignores_q1_and_trains_on_concatenated_datasets(tiny_data, tmp_path):
    """Joint 1 turns about the gravity axis: M, C and g do not depend on q1, and
    the default rigid net does not see it (a rotation of the whole arm about a
    vertical axis changes neither kinetic nor potential energy)."""
    nn.save_dataset(tmp_path / "a.npz", tiny_data)
    two = nn.concat_datasets([nn.load_dataset(tmp_path / "a.npz"), tiny_data])
    n = len(tiny_data["split"])
    assert len(two["split"]) == 2 * n and (two["split"][n:] == tiny_data["split"]).all()
    assert two["segment"][n:].min() > two["segment"][:n].max()
    assert len(json.loads(two["meta"])["parts"]) == 2
    w = nn.train(two, "rigid", seed=1, epochs=1, quiet=True, width=8)
    assert all(j != 0 for _, j in w["networks"][0]["inputs"]) and len(w["networks"][0]["inputs"]) == 10
    nn.export(w, tmp_path / "r.json")
    m = _core.NeuralInverseModel(str(tmp_path / "r.json"))
    X = np.concatenate([tiny_data["q"], tiny_data["qd"], tiny_data["qdd"]], axis=1)[:200]
    X2 = X.copy()
    X2[:, 0] += 1.234
    np.testing.assert_array_equal(m.tau_batch(X), m.tau_batch(X2))
    with pytest.raises(ValueError, match="q_joints must name joints 0..5"):
        nn.train(tiny_data, "rigid", epochs=1, quiet=True, width=8, q_joints=[6])
    # the true plant's inverse dynamics has the same invariance (the premise, checked independently)
    sc = _core.load_scenario(str(scenario_path("thesis")))
    dyn = _core.Dynamics(sc.plant)
    a = np.array([dyn.inverse_dynamics(x[:6], x[6:12], x[12:]) for x in X[:20]])
    b = np.array([dyn.inverse_dynamics(x[:6], x[6:12], x[12:]) for x in X2[:20]])
    assert np.abs(a).max() > 1.0
    np.testing.assert_allclose(a, b, atol=1e-9 * np.abs(a).max())


@pytest.mark.process
def test_cli_collect_train_eval_and_their_refusals(tmp_path):
    """The three verbs as a user runs them (the installed `densort`), and bad input:
    a broken dataset, a missing weight file, an impossible --q-joints: exit 2, the
    reason on stderr, no weight file written."""
    exe = str(Path(sys.executable).with_name("densort"))
    run = lambda *a: subprocess.run([exe, "nn", *a], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    r = run("collect", "-o", "d.npz", "--seconds", "5", "--seed", "4")
    assert r.returncode == 0 and "samples (train" in r.stdout, r.stderr
    n = len(nn.load_dataset(tmp_path / "d.npz")["split"])
    r = run("train", "d.npz", "d.npz", "-o", "w.json", "--arch", "rigid", "--epochs", "1", "--width", "8", "--quiet")
    assert r.returncode == 0 and "wrote w.json" in r.stdout, r.stderr
    w = json.loads((tmp_path / "w.json").read_text())
    assert w["version"] == 2 and len(w["dataset"]["parts"]) == 2 and len(w["networks"][0]["layers"][0]["bias"]) == 8
    r = run("eval", "w.json", "d.npz", "--all")
    assert r.returncode == 0 and f"{n} samples (every split)" in r.stdout and len(r.stdout.strip().splitlines()) == 8, (
        r.stdout
    )
    (tmp_path / "bad.npz").write_text("not a dataset")
    for args, message in (
        (("train", "bad.npz", "-o", "x.json"), "bad.npz: not a densort dataset"),
        (("eval", "missing.json", "d.npz"), "missing.json: cannot open file"),
        (("train", "d.npz", "-o", "x.json", "--arch", "rigid", "--q-joints", "7"), "q_joints must name joints 0..5"),
    ):
        r = run(*args)
        assert r.returncode == 2 and message in r.stderr, (args, r.returncode, r.stderr)
    assert not (tmp_path / "x.json").exists()


@pytest.mark.slow
def test_nn_vs_in_the_thesis_scenario_keeps_the_dissertations_bounds():
    beta = ex.size_beta_nn("thesis")["beta"]
    peaks = {}
    for name in ("nn_vs_2s", "nn_vs_10s"):
        rows = ex.run_experiment(name, "thesis", beta=beta)["metrics"]
        peaks[name] = np.array([r["peak_deg"] for r in rows])
    # the target: < 3 deg (2 s) and < 1 deg (10 s) on every joint; the dissertation's §7.3 is
    # stricter on 2 s moves: joints 4 and 6 < 3 deg, the others < 1.5 deg
    assert (peaks["nn_vs_2s"] < np.array([1.5, 1.5, 1.5, 3.0, 1.5, 3.0])).all(), peaks
    assert peaks["nn_vs_10s"].max() < 1.0, peaks


@pytest.mark.slow
def test_dataset_from_an_engine_log_recovers_the_plants_acceleration(tmp_path):
    """collect_from_log on an lcm-logger file of DENSORT_STATUS: here written from
    an in-process run (the engine's own loop, bit-identical to --clock virtual),
    so the true acceleration is known: the offline qdd must match it."""
    import lcm

    from densort.lcmtypes import status_t

    sc = _core.load_scenario(str(densort.data_path("scenarios/thesis.yaml")))
    pid, vs = nn._controller_gains()
    sim = _core.Simulation(sc, _core.ControllerKind.CTPID, pid, vs)
    start = np.radians([0, 0, 90, 0, 0, 0])
    sim.reset(start, start)
    L = sim.run([(0.5, np.radians([30, -20, 110, 25, -30, 40]), 2.0), (3.0, start, 1.5)], 5.0)
    path = tmp_path / "engine.lcmlog"
    ev = lcm.EventLog(str(path), "w", overwrite=True)
    for k in range(len(L["t"])):
        m = status_t()
        m.utime, m.cycle, m.njoints, m.state, m.drive_fresh = int(k * 1000), k, 6, 2, True
        m.q, m.qd, m.tau_cmd = L["q"][k].tolist(), L["qd"][k].tolist(), L["tau_cmd"][k].tolist()
        m.saturated = bool(L["saturated"][k])
        ev.write_event(m.utime, "DENSORT_STATUS", m.encode())
    ev.close()
    data = nn.collect_from_log(path, stride=1)
    assert set(data) >= {"q", "qd", "qd_est", "qdd", "tau", "split", "meta"} and len(data["q"]) > 4000
    # align with the run: the kept samples are rows of the measured q; find them by cycle
    idx = np.array([np.flatnonzero((L["q"] == row).all(axis=1))[0] for row in data["q"][::50]])
    true_qdd = L["qdd_true"][idx]
    for j in range(6):
        assert np.corrcoef(data["qdd"][::50][:, j], true_qdd[:, j])[0, 1] > 0.99, j
    np.testing.assert_array_equal(data["tau"][::50], L["tau_cmd"][idx])
    with pytest.raises(ValueError, match="empty file|no DENSORT_STATUS"):
        empty = tmp_path / "empty.lcmlog"
        lcm.EventLog(str(empty), "w", overwrite=True).close()
        nn.collect_from_log(empty)


def _val_loss(w, data, ref):
    """The training's validation loss: mean squared torque error on the validation split, per
    joint in units of `ref`'s output scale (the torque std the warm start keeps)."""
    va = data["split"] == 1
    pred = nn.torch_reference(w, data["q"][va], data["qd"][va], data["qdd"][va])
    ysd = np.asarray(ref["networks"][0]["output_scale"])
    return float(np.mean(((pred - data["tau"][va]) / ysd) ** 2))


@pytest.mark.slow
@pytest.mark.parametrize("arch", ["rigid", "default"])
def test_warm_start_continues_from_the_file_and_is_never_worse_on_validation(tiny_data, tmp_path, arch):
    """nn.train(init=...): the start's architecture, width, inputs and normalisation kept; its
    weights the start; the result no worse on the validation split than the start, even when
    training diverges (a learning rate of 10); a file of another architecture refused."""
    start = nn.train(tiny_data, arch, seed=5, epochs=1, quiet=True, width=8)  # a weak net to start from
    nn.export(start, tmp_path / "start.json")
    s0 = start["networks"][0]
    tuned = nn.train(tiny_data, arch, seed=0, epochs=3, quiet=True, init=tmp_path / "start.json")
    t0 = tuned["networks"][0]
    for k in ("inputs", "input_offset", "input_scale", "output_scale", "output_offset", "outputs"):
        assert t0[k] == s0[k], k
    assert [np.shape(l["weight"]) for l in t0["layers"]] == [np.shape(l["weight"]) for l in s0["layers"]]
    if arch == "rigid":
        assert {k: t0["head"][k] for k in ("qd_scale", "mass_scale")} == {
            k: s0["head"][k] for k in ("qd_scale", "mass_scale")
        }
    assert tuned["warm_start"]["seed"] == 5
    a, b = _val_loss(start, tiny_data, start), _val_loss(tuned, tiny_data, start)
    assert b < a, (a, b)  # three more epochs from the start: better than the start
    # a learning rate that diverges: every epoch is worse, and the start is what comes back
    wild = nn.train(tiny_data, arch, seed=0, epochs=2, quiet=True, init=start, lr=10.0)
    assert wild["networks"][0]["layers"] == s0["layers"]
    other = "default" if arch == "rigid" else "rigid"
    with pytest.raises(ValueError, match=f"architecture is '{arch}', not '{other}'"):
        nn.train(tiny_data, other, epochs=1, quiet=True, init=start)
    with pytest.raises(ValueError, match="thesis nets"):
        nn.train(
            tiny_data, "thesis", epochs=1, quiet=True, init=json.loads(densort.data_path("nn/thesis.json").read_text())
        )
