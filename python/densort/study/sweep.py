"""Monte-Carlo robustness sweeps of the real engine on Ray (docs/sweeps.md).

A sweep spec (YAML, ``data/sweeps/thesis.yaml`` documents every field) declares
distributions over the plant's uncertainty — per-link mass and inertia factors,
the payload's mass and offset, per-joint friction factors, a transport delay,
encoder and current noise — the controllers and gain sets to compare, the
moves, and the number of scenarios. Scenario ``k`` is drawn from its own
random stream, ``numpy.random.default_rng(SeedSequence([seed, k]))``, so it is
the same whatever the batching, the number of workers or the order the
results come in; every controller runs on the same scenarios.

Each run is the real engine — ``densort.Engine`` on the simulated drive, the
supervisor included, on the virtual clock — with the run's scenario written
as a scenario file (the fields of ``data/scenarios/thesis.yaml`` plus
``plant.mass_scale``, ``friction_scale``, ``delay_cycles``,
``encoder_noise_counts``). The gains go through the engine's own request path
(validation, blend) before the moves, as a client would send them.

Ray runs the runs in batches (one task = ``batch`` runs); rows stream into a
Parquet table (pyarrow), one row per run, as each task completes, and each run
id is written once: a task whose worker dies is retried by Ray, and its rows
come back only from the attempt that finished.

    densort sweep SWEEP.yaml [--address ray://...|auto] [--num-cpus N] [--batch N] [--out DIR]
    densort sweep replay RUN_ID [--dir DIR]        # the run again, compared bit for bit
    densort sweep tune SWEEP.yaml                   # robust tuning (densort.sweep_tune)
    densort sweep maps DIR                         # the maps again from a results table
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Iterable, List, Optional, Sequence

import numpy as np

from densort import _core
from densort.control.reasons import STATES, Refused
from densort.errors import ConfigError, MissingFileError
from densort.model.data import data_path
from densort.sim.engine import Engine
from densort.sim.tracking import metrics
from densort.study.experiments import size_beta

N_JOINTS = 6
# payload inertia about its COM per kg: the thesis scenario's 1 kg payload (a short cylinder)
PAYLOAD_INERTIA_PER_KG = [3.58e-4, 3.58e-4, 4.5e-4, 0.0, 0.0, 0.0]
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
# the columns a replay compares bit for bit: all but where and how long it ran
NONDETERMINISTIC = ("wall_s", "cpu_s", "worker")


class SpecError(ConfigError):
    """A malformed sweep spec: the message names the file and the field."""


# ------------------------------------------------------------------ distributions
def _dist(x, where: str):
    """A distribution spec -> a sampler f(rng) -> float. Forms: a number (fixed);
    {uniform: [lo, hi]}; {loguniform: [lo, hi]} (lo > 0); {normal: [mean, sd]};
    {choice: [v1, v2, ...]}."""
    if isinstance(x, bool):
        raise SpecError(f"{where}: expected a number or a distribution, got {x!r}")
    if isinstance(x, (int, float)):
        v = float(x)
        if not math.isfinite(v):
            raise SpecError(f"{where}: not finite")
        return ("fixed", (v,))
    if not isinstance(x, dict) or len(x) != 1:
        raise SpecError(f"{where}: expected a number or one of {{uniform|loguniform|normal|choice: [...]}}, got {x!r}")
    ((kind, args),) = x.items()
    if not isinstance(args, list) or not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args):
        raise SpecError(f"{where}.{kind}: expected a list of numbers, got {args!r}")
    a = [float(v) for v in args]
    if not all(math.isfinite(v) for v in a):
        raise SpecError(f"{where}.{kind}: not finite")
    if kind in ("uniform", "loguniform"):
        if len(a) != 2 or not a[0] <= a[1]:
            raise SpecError(f"{where}.{kind}: expected [low, high] with low <= high, got {args}")
        if kind == "loguniform" and not a[0] > 0:
            raise SpecError(f"{where}.loguniform: low must be > 0, got {a[0]}")
    elif kind == "normal":
        if len(a) != 2 or not a[1] >= 0:
            raise SpecError(f"{where}.normal: expected [mean, sd] with sd >= 0, got {args}")
    elif kind == "choice":
        if not a:
            raise SpecError(f"{where}.choice: empty")
    else:
        raise SpecError(f"{where}: unknown distribution '{kind}' (uniform, loguniform, normal, choice)")
    return (kind, tuple(a))


def _draw(d, rng: np.random.Generator) -> float:
    kind, a = d
    if kind == "fixed":
        return a[0]
    if kind == "uniform":
        return float(rng.uniform(a[0], a[1]))
    if kind == "loguniform":
        return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
    if kind == "normal":
        return float(rng.normal(a[0], a[1]))
    return float(a[int(rng.integers(len(a)))])


def _per(x, n: int, where: str):
    """One distribution for every link/joint (each drawn independently), or a list of n."""
    if isinstance(x, list):
        if len(x) != n:
            raise SpecError(f"{where}: expected one distribution or {n}, got {len(x)}")
        return [_dist(v, f"{where}[{i}]") for i, v in enumerate(x)]
    d = _dist(x, where)
    return [d] * n


# Uncertain parameters, in the order their draws are made (a fixed order: adding a
# parameter to a spec changes only the draws after it).
UNCERTAIN = (
    "mass_scale",
    "friction_scale",
    "payload_mass",
    "payload_com",
    "delay_cycles",
    "encoder_noise_counts",
    "current_noise_A",
)


@dataclasses.dataclass
class Spec:
    """A resolved sweep: every path read, every gain a number (JSON-able, what a task gets)."""

    name: str
    seed: int
    scenarios: int
    engine: str  # engine config path
    base: dict  # the base scenario file's content, paths absolute
    uncertainty: dict  # parameter -> distribution(s)
    controllers: List[dict]  # {name, controller, pid: {kp,kv,ki}, vs: {F, alpha, beta, boundary_layer, injection}}
    warmup_s: float
    moves: List[dict]  # {q_deg, duration, hold}
    bounds: dict  # {peak_error_deg: [n], settling_s, settle_band_deg}
    source: str = ""

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    @staticmethod
    def from_json(d: dict) -> Spec:
        d = dict(d)
        d["uncertainty"] = {k: _canon(x) for k, x in d["uncertainty"].items()}
        return Spec(**d)

    @property
    def runs(self) -> int:
        return self.scenarios * len(self.controllers)

    def run_id(self, scenario: int, controller: str) -> str:
        return f"{self.name}.{scenario:05d}.{controller}"


def _canon(x):
    """A distribution (kind, args) or a list of them, back from JSON lists."""
    if isinstance(x, (list, tuple)) and len(x) == 2 and isinstance(x[0], str):
        return (x[0], tuple(float(v) for v in x[1]))
    return [_canon(v) for v in x]


def _num(d: dict, key: str, where: str, default=None, lo=None, hi=None) -> float:
    if key not in d:
        if default is None:
            raise SpecError(f"{where}: missing field '{key}'")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise SpecError(f"{where}.{key}: expected a finite number, got {v!r}")
    v = float(v)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise SpecError(f"{where}.{key}: {v} is outside [{lo}, {hi}]")
    return v


def _resolve_data(name: str, base_dir: Path) -> Path:
    for p in (Path(name), base_dir / name, data_path(name)):
        if p.exists():
            return p.resolve()
    raise SpecError(f"{name}: no such file (relative to {base_dir} or densort's data folder)")


def _base_scenario(name: str, base_dir: Path) -> dict:
    """The base scenario's YAML as a dict, its robot and drive paths made absolute."""
    import yaml

    p = Path(name)
    if not p.suffix:
        p = Path(f"scenarios/{name}.yaml")
    path = _resolve_data(str(p), base_dir)
    d = yaml.safe_load(path.read_text())
    for sec in ("plant", "model"):
        for k in ("robot", "drive"):
            if isinstance(d.get(sec), dict) and k in d[sec]:
                f = Path(d[sec][k])
                for cand in (path.parent / f, path.parent.parent / f):
                    if cand.exists():
                        d[sec][k] = str(cand.resolve())
                        break
    return d


def _gains(entry: dict, where: str, base_dir: Path) -> dict:
    """A controller entry's gains as numbers: its gains file, with boundary_layer,
    beta (numbers, a factor `beta_scale`, or 'sized': the dissertation's sizing,
    densort.study.experiments.size_beta) and alpha_scale applied."""
    path = _resolve_data(str(entry.get("gains", "gains/certified.yaml")), base_dir)
    pid, vs, _ = _core.load_gains(str(path))
    F = np.asarray(vs.F, float)
    alpha = np.asarray(vs.alpha, float) * _num(entry, "alpha_scale", where, 1.0, 0.0)
    beta = np.asarray(vs.beta, float)
    b = entry.get("beta")
    if b == "sized":
        beta = np.asarray(size_beta("thesis")["beta"], float)
    elif b is not None:
        bb = np.atleast_1d(np.asarray(b, float))
        if bb.size not in (1, N_JOINTS) or not np.isfinite(bb).all():
            raise SpecError(f"{where}.beta: expected 'sized', one number or {N_JOINTS}")
        beta = np.broadcast_to(bb, (N_JOINTS,)).copy()
    beta = beta * _num(entry, "beta_scale", where, 1.0, 0.0)
    bl = _num(entry, "boundary_layer", where, float(vs.boundary_layer), 0.0)
    return {
        "pid": {
            "kp": np.asarray(pid.kp, float).tolist(),
            "kv": np.asarray(pid.kv, float).tolist(),
            "ki": np.asarray(pid.ki, float).tolist(),
        },
        "vs": {
            "F": F.tolist(),
            "alpha": alpha.tolist(),
            "beta": beta.tolist(),
            "boundary_layer": bl,
            "injection": str(vs.injection),
        },
        "gains_file": str(path),
    }


CONTROLLER_KINDS = ("ct", "ctpid", "ctpid_vs")
INTEGRATORS = ("rk4", "rk4_frozen_inertia", "rk4_frozen_rigid_body")


def spec_path(name_or_path: str) -> Path:
    """A spec file, or the name of one shipped in densort's data folder (data/sweeps/NAME.yaml)."""
    p = Path(name_or_path)
    if p.exists() or p.suffix in (".yaml", ".yml"):
        return p
    q = data_path(f"sweeps/{name_or_path}.yaml")
    return q if q.exists() else p


def read_mapping(path: Path, what: str, fields: str, error=None) -> dict:
    """A YAML file that must hold a mapping (a sweep spec, a search space): its dict,
    or `error` (SpecError by default) naming the file and what it should hold."""
    import yaml

    error = error or SpecError
    try:
        d = yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise error(f"{path}: cannot read the {what}: {e}") from None
    if not isinstance(d, dict):
        raise error(f"{path}: expected a mapping {fields}")
    return d


def load_spec(path, scenarios: Optional[int] = None) -> Spec:
    """Read and resolve a sweep spec; SpecError names the file and the field."""
    path = Path(path)
    d = read_mapping(path, "sweep spec", "(name, scenarios, uncertainty, controllers, moves, bounds)")
    known = {
        "name",
        "description",
        "seed",
        "scenarios",
        "engine",
        "base_scenario",
        "integrator",
        "substeps",
        "uncertainty",
        "controllers",
        "moves",
        "bounds",
    }
    for k in d:
        if k not in known:
            raise SpecError(f"{path}: unknown field '{k}' (known: {', '.join(sorted(known))})")
    w = str(path)
    name = str(d.get("name", path.stem))
    if not _NAME.match(name):
        raise SpecError(f"{w}.name: letters, digits and _ only, got {name!r}")
    base_dir = path.parent
    seed = int(_num(d, "seed", w, 0, 0, 2**63 - 1))
    n = int(_num(d, "scenarios", w, None, 1, 10**9)) if scenarios is None else int(scenarios)
    engine = str(_resolve_data(str(d.get("engine", "engine/thesis.yaml")), base_dir))
    base = _base_scenario(str(d.get("base_scenario", "thesis")), base_dir)
    if "integrator" in d:  # the plant's integrator (plant.hpp)
        if d["integrator"] not in INTEGRATORS:
            raise SpecError(f"{w}.integrator: one of {', '.join(INTEGRATORS)}, got {d['integrator']!r}")
        base.setdefault("plant", {})["integrator"] = d["integrator"]
    if "substeps" in d:
        base.setdefault("plant", {})["substeps"] = int(_num(d, "substeps", w, None, 1, 1000))
    u = d.get("uncertainty") or {}
    if not isinstance(u, dict):
        raise SpecError(f"{w}.uncertainty: expected a mapping")
    unc = {}
    for k, x in u.items():
        where = f"{w}.uncertainty.{k}"
        if k in ("mass_scale", "friction_scale"):
            unc[k] = _per(x, N_JOINTS, where)
        elif k == "payload_com":
            unc[k] = _per(x, 3, where)
        elif k in ("payload_mass", "delay_cycles", "encoder_noise_counts", "current_noise_A"):
            unc[k] = _dist(x, where)
        else:
            raise SpecError(f"{where}: unknown parameter (known: {', '.join(UNCERTAIN)})")
    ctrls = d.get("controllers")
    if not isinstance(ctrls, list) or not ctrls:
        raise SpecError(f"{w}.controllers: expected a non-empty list")
    controllers, names = [], set()
    for i, c in enumerate(ctrls):
        where = f"{w}.controllers[{i}]"
        if not isinstance(c, dict):
            raise SpecError(f"{where}: expected a mapping {{name, controller, gains}}")
        cn = str(c.get("name", ""))
        if not _NAME.match(cn) or cn in names:
            raise SpecError(f"{where}.name: a unique name of letters, digits and _ is needed, got {cn!r}")
        names.add(cn)
        kind = c.get("controller", "ctpid_vs")
        if kind not in CONTROLLER_KINDS:
            raise SpecError(f"{where}.controller: one of {', '.join(CONTROLLER_KINDS)}, got {kind!r}")
        controllers.append({"name": cn, "controller": kind, **_gains(c, where, base_dir)})
    mv = d.get("moves")
    if not isinstance(mv, dict) or not isinstance(mv.get("sequence"), list) or not mv["sequence"]:
        raise SpecError(f"{w}.moves: expected {{warmup_s, sequence: [{{q_deg, duration, hold}}, ...]}}")
    warmup = _num(mv, "warmup_s", f"{w}.moves", 1.0, 0.0, 600.0)
    moves = []
    for i, m in enumerate(mv["sequence"]):
        where = f"{w}.moves.sequence[{i}]"
        if not isinstance(m, dict):
            raise SpecError(f"{where}: expected {{q_deg, duration, hold}}")
        q = m.get("q_deg")
        if not isinstance(q, list) or len(q) != N_JOINTS:
            raise SpecError(f"{where}.q_deg: expected {N_JOINTS} angles")
        q = [float(x) for x in q]
        if not all(math.isfinite(x) for x in q):
            raise SpecError(f"{where}.q_deg: not finite")
        moves.append(
            {
                "q_deg": q,
                "duration": _num(m, "duration", where, None, 1e-3, 3600.0),
                "hold": _num(m, "hold", where, 1.0, 0.0, 3600.0),
            }
        )
    b = d.get("bounds") or {}
    if not isinstance(b, dict):
        raise SpecError(f"{w}.bounds: expected a mapping")
    pe = b.get("peak_error_deg", 2.5)
    pe = (
        np.broadcast_to(np.atleast_1d(np.asarray(pe, float)), (N_JOINTS,)).tolist()
        if np.atleast_1d(np.asarray(pe, float)).size in (1, N_JOINTS)
        else None
    )
    if pe is None or not all(math.isfinite(x) and x > 0 for x in pe):
        raise SpecError(f"{w}.bounds.peak_error_deg: one positive number or {N_JOINTS}")
    bounds = {
        "peak_error_deg": pe,
        "settling_s": _num(b, "settling_s", f"{w}.bounds", math.inf, 0.0),
        "settle_band_deg": _num(b, "settle_band_deg", f"{w}.bounds", 0.1, 1e-9),
    }
    return Spec(name, seed, n, engine, base, unc, controllers, warmup, moves, bounds, str(path.resolve()))


# ------------------------------------------------------------------ scenarios
def sample(spec: Spec, k: int) -> dict:
    """Scenario k's parameters (deterministic in (spec.seed, k)); undeclared ones keep the base scenario's."""
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, k]))
    plant = spec.base.get("plant", {})
    pay = plant.get("payload") or {}
    out = {
        "mass_scale": [1.0] * N_JOINTS,
        "friction_scale": [1.0] * N_JOINTS,
        "payload_mass": float(pay.get("mass", 0.0)),
        "payload_com": [float(x) for x in pay.get("com", [0, 0, 0])],
        "delay_cycles": int(plant.get("delay_cycles", 0)),
        "encoder_noise_counts": float(plant.get("encoder_noise_counts", 0.0)),
        "current_noise_A": float(plant.get("current_noise_A", 0.0)),
    }
    for key in UNCERTAIN:
        if key not in spec.uncertainty:
            continue
        d = spec.uncertainty[key]
        if isinstance(d, list):
            out[key] = [_draw(x, rng) for x in d]
        else:
            out[key] = _draw(d, rng)
    out["delay_cycles"] = int(round(out["delay_cycles"]))
    out["payload_mass"] = max(0.0, out["payload_mass"])
    out["mass_scale"] = [max(1e-3, x) for x in out["mass_scale"]]
    out["friction_scale"] = [max(0.0, x) for x in out["friction_scale"]]
    out["encoder_noise_counts"] = max(0.0, out["encoder_noise_counts"])
    out["current_noise_A"] = max(0.0, out["current_noise_A"])
    out["noise_seed"] = int(rng.integers(1, 2**31))
    return out


def scenario_dict(spec: Spec, p: dict) -> dict:
    """The scenario file of a run: the base scenario with the run's plant."""
    import copy

    s = copy.deepcopy(spec.base)
    s["name"] = f"{spec.name}_run"
    pl = s.setdefault("plant", {})
    pl["mass_scale"] = list(p["mass_scale"])
    pl["friction_scale"] = list(p["friction_scale"])
    m = p["payload_mass"]
    if m > 0:
        pl["payload"] = {"mass": m, "com": list(p["payload_com"]), "inertia": [m * x for x in PAYLOAD_INERTIA_PER_KG]}
    else:
        pl.pop("payload", None)
    pl["delay_cycles"] = p["delay_cycles"]
    pl["encoder_noise_counts"] = p["encoder_noise_counts"]
    pl["encoder_noise_seed"] = p["noise_seed"]
    pl["current_noise_A"] = p["current_noise_A"]
    pl["current_noise_seed"] = p["noise_seed"] + 1
    return s


def param_columns(p: dict) -> dict:
    """Flat columns of a scenario's parameters (the table's and the maps' names)."""
    c = {}
    for j in range(N_JOINTS):
        c[f"mass_scale_{j + 1}"] = float(p["mass_scale"][j])
    for j in range(N_JOINTS):
        c[f"friction_scale_{j + 1}"] = float(p["friction_scale"][j])
    c["payload_mass"] = float(p["payload_mass"])
    for a, v in zip("xyz", p["payload_com"]):
        c[f"payload_com_{a}"] = float(v)
    c["delay_cycles"] = int(p["delay_cycles"])
    c["encoder_noise_counts"] = float(p["encoder_noise_counts"])
    c["current_noise_A"] = float(p["current_noise_A"])
    c["noise_seed"] = int(p["noise_seed"])
    return c


# ------------------------------------------------------------------ one run
def _gain_objects(c: dict):
    pid = _core.PidGains(kp=c["pid"]["kp"], kv=c["pid"]["kv"], ki=c["pid"]["ki"])
    v = c["vs"]
    vs = _core.VsGains(
        F=np.asarray(v["F"], float),
        alpha=v["alpha"],
        beta=v["beta"],
        boundary_layer=float(v["boundary_layer"]),
        injection=v["injection"],
    )
    return pid, vs


def run_metrics(log: dict, windows, bounds: dict, dt: float) -> dict:
    """Per joint: peak |e|, RMS e [deg] over the record; settling time to the band after
    each move's end (worst of the moves; inf if never); peak |tau_cmd| [N m]; chatter
    (RMS of the cycle-to-cycle torque change in the holds, from 1 s after a move's end)
    [N m], as densort.sim.tracking.metrics."""
    rows = metrics(
        {"q": log["q"], "q_ref": log["q_ref"], "t": log["t"], "tau_cmd": log["tau_cmd"], "windows": windows},
        band_deg=bounds["settle_band_deg"],
    )
    out = {}
    for k in ("peak_deg", "rms_deg", "settling_s", "peak_tau_Nm", "chatter_Nm"):
        for r in rows:
            out[f"{k}_{r['joint']}"] = float(r[k])
    return out


def run_one(spec: Spec, k: int, controller: dict, keep_log: bool = False) -> dict:
    """Scenario k under one controller, on the real engine: the row of the table
    (and the status log under '_log' with keep_log)."""
    t0, c0 = time.perf_counter(), time.process_time()
    p = sample(spec, k)
    row = {
        "run_id": spec.run_id(k, controller["name"]),
        "scenario": k,
        "controller": controller["name"],
        "law": controller["controller"],
        **param_columns(p),
    }
    fd, path = tempfile.mkstemp(prefix=f"densort_sweep_{os.getpid()}_", suffix=".yaml")
    refused = 0
    try:
        with os.fdopen(fd, "w") as f:  # JSON is YAML (flow style), and 20x faster to write than yaml.safe_dump
            json.dump(scenario_dict(spec, p), f)
        eng = Engine(spec.engine, scenario=path)
    finally:
        os.unlink(path)
    windows = []
    try:
        pid, vs = _gain_objects(controller)
        try:
            eng.set_gains(pid, vs)
            eng.select_controller(controller["controller"])
        except Refused as e:
            refused = int(e.code) if hasattr(e, "code") else -1
        eng.run(spec.warmup_s)
        start = int(eng.status()["cycle"])
        eng.log(clear=True)
        for m in spec.moves:
            if refused:
                break
            try:
                r = eng.move(m["q_deg"], m["duration"], degrees=True, wait=False)
            except Refused as e:
                refused = int(e.code) if hasattr(e, "code") else -1
                break
            t_start = (int(r["cycle"]) - start) * eng.dt
            T = float(r["duration"])
            eng.run(T + m["hold"])
            windows.append((t_start, t_start + T, t_start + T + m["hold"]))
        log = eng.log()
        final = eng.status()
    finally:
        eng.close()
    t = (log["cycle"] - start) * eng.dt
    log["t"] = t
    row.update(run_metrics(log, windows, spec.bounds, eng.dt))
    fault = log["fault_code"]
    nz = np.nonzero(fault)[0]
    row["fault_code"] = int(fault[nz[0]]) if len(nz) else 0
    row["fault_t"] = float(t[nz[0]]) if len(nz) else math.nan
    row["refused"] = refused
    row["end_state"] = STATES.get(int(final["state"]), "?")
    row["saturated_fraction"] = float(np.mean(log["saturated"])) if len(t) else 0.0
    peaks = np.array([row[f"peak_deg_{j + 1}"] for j in range(N_JOINTS)])
    sett = np.array([row[f"settling_s_{j + 1}"] for j in range(N_JOINTS)])
    chat = np.array([row[f"chatter_Nm_{j + 1}"] for j in range(N_JOINTS)])
    row["max_peak_deg"] = float(peaks.max())
    row["max_settling_s"] = float(sett.max())
    row["chatter_Nm"] = float(np.sqrt(np.mean(chat**2)))
    row["completed"] = len(windows) == len(spec.moves)
    row["within_bounds"] = bool(
        row["completed"]
        and row["fault_code"] == 0
        and refused == 0
        and (peaks <= np.asarray(spec.bounds["peak_error_deg"])).all()
        and row["max_settling_s"] <= spec.bounds["settling_s"]
    )
    row["sim_s"] = float(len(t) * eng.dt + spec.warmup_s)
    row["wall_s"] = time.perf_counter() - t0
    row["cpu_s"] = time.process_time() - c0  # this process's CPU time (a worker runs one task at a time)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    if keep_log:
        row["_log"] = log
        row["_windows"] = windows
    return row


def run_batch(spec_json: dict, runs: Sequence[tuple]) -> List[dict]:
    """One task: runs [(scenario, controller index)] of a spec; the rows."""
    spec = Spec.from_json(spec_json)
    return [run_one(spec, k, spec.controllers[c]) for k, c in runs]


# ------------------------------------------------------------------ the sweep
def all_runs(spec: Spec, scenarios: Optional[Iterable[int]] = None) -> List[tuple]:
    ks = range(spec.scenarios) if scenarios is None else scenarios
    return [(k, c) for k in ks for c in range(len(spec.controllers))]


def default_batch(n_runs: int, cpus: int) -> int:
    """Batch size: at least 8 tasks per CPU for the load balance and a small loss on a
    retry, at most 16 runs a task; the measured per-task overhead (docs/sweeps.md, a few
    ms) is then below 1 % of a task's work."""
    return int(max(1, min(16, math.ceil(n_runs / (8 * max(1, cpus))))))


class ParquetSink:
    """Rows -> a Parquet file, one row group per completed task; each run id once."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.writer = None
        self.schema = None
        self.seen = set()
        self.duplicates = 0
        self.rows = 0

    def write(self, rows: List[dict]) -> int:
        import pyarrow as pa
        import pyarrow.parquet as pq

        fresh = []
        for r in rows:
            if r["run_id"] in self.seen:
                self.duplicates += 1
                continue
            self.seen.add(r["run_id"])
            fresh.append(r)
        if not fresh:
            return 0
        if self.writer is None:
            t = pa.Table.from_pylist(fresh)
            self.schema = t.schema
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = pq.ParquetWriter(str(self.path), self.schema)
        else:
            t = pa.Table.from_pylist(fresh, schema=self.schema)
        self.writer.write_table(t)
        self.rows += len(fresh)
        return len(fresh)

    def close(self):
        if self.writer is not None:
            self.writer.close()


def _ray_init(address: Optional[str], num_cpus: Optional[int]):
    import ray

    if ray.is_initialized():
        return False
    kw = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    if address:
        ray.init(address=address, **kw)
    else:
        ray.init(num_cpus=num_cpus, **kw)
    return True


def run_sweep(
    spec: Spec,
    out_dir,
    address: Optional[str] = None,
    num_cpus: Optional[int] = None,
    batch: Optional[int] = None,
    runs: Optional[List[tuple]] = None,
    progress: bool = True,
    on_task_done: Optional[Callable[[int, int], None]] = None,
    max_retries: int = 5,
) -> dict:
    """Run the sweep on Ray; returns {table, rows, duplicates, tasks, wall_s, batch}.
    Writes DIR/spec.json (the resolved spec: what replay needs) and DIR/results.parquet.
    on_task_done(done_tasks, total_tasks) is called after each task's rows are written."""
    from .._extras import require

    ray = require("ray", "sweep")

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.json").write_text(json.dumps(spec.to_json(), indent=1))
    runs = all_runs(spec) if runs is None else runs
    started = _ray_init(address, num_cpus)
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        b = batch or default_batch(len(runs), cpus)
        task = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(run_batch)
        spec_ref = ray.put(spec.to_json())
        pending = [task.remote(spec_ref, runs[i : i + b]) for i in range(0, len(runs), b)]
        total = len(pending)
        sink = ParquetSink(out / "results.parquet")
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(runs), unit="run", desc=f"sweep {spec.name}", file=sys.stderr, smoothing=0.05)
        t0 = time.perf_counter()
        done = 0
        try:
            while pending:
                # every task that has finished (at least one): one wait per few tasks, not per task,
                # so a sweep of 10^5 tasks does not spend its driver on scanning the pending list
                ready, pending = ray.wait(pending, num_returns=1)
                if pending:
                    more, pending = ray.wait(pending, num_returns=len(pending), timeout=0)
                    ready += more
                for ref in ready:
                    rows = ray.get(ref)
                    n = sink.write(rows)
                    done += 1
                    if bar is not None:
                        bar.update(n)
                    if on_task_done is not None:
                        on_task_done(done, total)
        finally:
            sink.close()
            if bar is not None:
                bar.close()
        wall = time.perf_counter() - t0
    finally:
        if started:
            ray.shutdown()
    return {
        "table": out / "results.parquet",
        "rows": sink.rows,
        "duplicates": sink.duplicates,
        "tasks": total,
        "wall_s": wall,
        "batch": b,
        "cpus": cpus,
    }


def read_table(path):
    import pyarrow.parquet as pq

    return pq.read_table(str(path))


# ------------------------------------------------------------------ replay
def parse_run_id(run_id: str):
    m = re.match(r"^([A-Za-z][A-Za-z0-9_]*)\.(\d+)\.([A-Za-z][A-Za-z0-9_]*)$", run_id)
    if not m:
        raise ConfigError(f"run id {run_id!r}: expected NAME.SCENARIO.CONTROLLER, e.g. thesis.00042.vs_certified")
    return m.group(1), int(m.group(2)), m.group(3)


def replay(run_id: str, sweep_dir=None, keep_log: bool = False) -> dict:
    """Run RUN_ID again from its sweep's spec.json; compare with its row in results.parquet.
    Returns {row, recorded, differences: [column, ...]} (empty: bit for bit)."""
    name, k, cname = parse_run_id(run_id)
    d = Path(sweep_dir) if sweep_dir else Path("out/sweeps") / name
    sj = d / "spec.json"
    if not sj.exists():
        raise MissingFileError(f"{sj}: no sweep spec (give the sweep's folder with --dir)")
    spec = Spec.from_json(json.loads(sj.read_text()))
    ctrl = [c for c in spec.controllers if c["name"] == cname]
    if not ctrl:
        raise ConfigError(f"{run_id}: controller '{cname}' is not in {sj}")
    row = run_one(spec, k, ctrl[0], keep_log=keep_log)
    recorded = None
    tp = d / "results.parquet"
    if tp.exists():
        import pyarrow.compute as pc

        t = read_table(tp)
        sel = t.filter(pc.equal(t["run_id"], run_id)).to_pylist()
        recorded = sel[0] if sel else None
    diffs = []
    if recorded is not None:
        for key, v in recorded.items():
            if key in NONDETERMINISTIC:
                continue
            w = row.get(key)
            same = (v == w) or (isinstance(v, float) and isinstance(w, float) and math.isnan(v) and math.isnan(w))
            if not same:
                diffs.append(f"{key}: recorded {v!r}, replayed {w!r}")
    return {"row": row, "recorded": recorded, "differences": diffs}
