"""Robust tuning (docs/sweeps.md): a plain search over PID and VS gains on the
sweep's own tasks.

Candidates are drawn from a grid: PID gains (Kp, Kv, Ki, the same on every
joint; Routh (3.21) checked), the certified surface and alpha designed for
them by the LMI (densort.lmi.design_arm: F, P and the least alpha of (4.10)
for a decay rate), alpha = a factor >= 1 times the larger of that alpha and
the certified file's (any alpha >= the certified one keeps (4.10)), beta the certified file's times a factor >= 1 (so beta
still exceeds the torque-error bound through M_hat^-1 of its robust section),
and the boundary layer delta. Every candidate is verified with
densort.lmi.verify before it runs — a candidate that fails is dropped and
counted — then all run on the same scenarios as one sweep. The search keeps
the candidates that meet the bounds on >= 99 % of the scenarios, and of those
the one with the least chatter (the median over its runs of the RMS over
joints of the cycle-to-cycle torque change in the holds); if none reaches 99 %,
the one with the largest fraction, and it says so.

search() is the per-joint search (`densort sweep tune SWEEP --space SPACE`): the same
candidates, but beta, alpha and the PID gains per joint, a coordinate search with
successive halving on the same tasks (data/sweeps/thesis_tune.yaml, docs/sweeps.md).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from densort.design import lmi
from densort.errors import ConfigError
from densort.model.data import data_path
from densort.study import sweep as sw
from densort.study.sweep_maps import summarise

# the search grid (every joint the same); (kp, kv, ki) with kp kv > ki (Routh (3.21))
PID_GRID = [
    (80.0, 80.0, 4.0),
    (100.0, 20.0, 50.0),
    (225.0, 30.0, 250.0),
    (400.0, 40.0, 400.0),
    (400.0, 40.0, 2000.0),
    (900.0, 60.0, 900.0),
]
ALPHA_SCALE = [1.0, 2.0, 4.0]
BETA_SCALE = [1.0, 1.5, 2.0, 4.0, 8.0]
LAYER = [0.02, 0.05, 0.1, 0.2, 0.4]
DECAY_RATE = 0.5
REQUIRED = 0.99


def _certified_base():
    return lmi.read_certificate(data_path("gains/certified.yaml"))


def _per_joint(x, n: int, name: str) -> np.ndarray:
    """One number for every joint, or one per joint."""
    v = np.atleast_1d(np.asarray(x, float))
    if v.size not in (1, n) or v.ndim != 1 or not np.isfinite(v).all():
        raise ConfigError(f"{name}: one number or {n} (one per joint), got {np.asarray(x).tolist()}")
    return np.broadcast_to(v, (n,)).astype(float)


def _tag(v: np.ndarray) -> str:
    """A knob's part of a candidate name: one number if every joint has it, else one per joint."""
    v = np.asarray(v, float)
    return f"{v[0]:g}" if np.all(v == v[0]) else "x".join(f"{x:g}" for x in v)


def candidate(kp, kv, ki, alpha_scale, beta_scale, layer: float, base=None) -> dict:
    """A candidate: the gains (as a sweep controller entry) and its certificate, verified.

    kp, kv, ki, alpha_scale and beta_scale are one number for every joint or one per
    joint (the design is per joint: a block-diagonal P, one (4.10) block per joint,
    densort.lmi.design_arm); the boundary layer delta is one number, as the engine's
    sgn_delta has one (controller.hpp)."""
    base = base or _certified_base()
    n = len(base.kp)
    kp, kv, ki = (_per_joint(x, n, k) for x, k in ((kp, "kp"), (kv, "kv"), (ki, "ki")))
    a_s, b_s = _per_joint(alpha_scale, n, "alpha_scale"), _per_joint(beta_scale, n, "beta_scale")
    layer = float(layer)
    cert = lmi.design_arm(kp, kv, ki, decay_rate=DECAY_RATE, per_joint=True)
    # alpha >= the certified one keeps (4.10); a well-damped PID needs none (alpha_c = 0), so the
    # factor applies to the larger of alpha_c and the certified file's alpha
    alpha = np.maximum(cert.alpha, np.asarray(base.alpha, float)) * a_s
    v = lmi.verify(cert.P, cert.F, alpha, cert.A, cert.B, cert.decay_rate)
    beta = np.asarray(base.beta, float) * b_s
    robust = copy.deepcopy(base.robust) if base.robust else None
    wb = np.asarray(robust["w_bound"], float) if robust and "w_bound" in robust else None
    robust_ok = bool(wb is not None and (beta > wb).all())
    gains = lmi.certificate_to_gains(
        cert, kp, kv, ki, beta, boundary_layer=layer, alpha_applied=alpha, injection="model", robust=robust
    )
    name = f"pid{_tag(kp)}_{_tag(kv)}_{_tag(ki)}_a{_tag(a_s)}_b{_tag(b_s)}_d{layer:g}".replace(".", "p").replace(
        "-", "m"
    )
    ctrl = {
        "name": name,
        "controller": "ctpid_vs",
        "pid": {"kp": kp.tolist(), "kv": kv.tolist(), "ki": ki.tolist()},
        "vs": {
            "F": lmi.joint_rows(cert.F, n).tolist(),
            "alpha": alpha.tolist(),
            "beta": beta.tolist(),
            "boundary_layer": layer,
            "injection": "model",
        },
        "gains_file": "",
    }
    knobs = {
        "kp": kp.tolist(),
        "kv": kv.tolist(),
        "ki": ki.tolist(),
        "alpha_scale": a_s.tolist(),
        "beta_scale": b_s.tolist(),
        "boundary_layer": layer,
    }
    if all(np.all(np.asarray(x) == np.asarray(x)[0]) for x in (kp, kv, ki, a_s, b_s)):
        knobs = {k: (x[0] if isinstance(x, list) else x) for k, x in knobs.items()}  # every joint the same
    return {
        "controller": ctrl,
        "gains": gains,
        "verdict": v,
        "certificate_ok": bool(v.ok),
        "robust_ok": robust_ok,
        "knobs": knobs,
    }


def candidates(n: int, seed: int = 0) -> List[dict]:
    """The certified gains' neighbourhood first (its PID and alpha, every beta factor, delta 0.1
    and 0.2: the certified set itself among them), then the rest of the n drawn from the grid."""
    base = _certified_base()
    grid = [(p, a, b, d) for p in PID_GRID for a in ALPHA_SCALE for b in BETA_SCALE for d in LAYER]
    near = [((80.0, 80.0, 4.0), 1.0, b, d) for d in (0.2, 0.1) for b in BETA_SCALE]
    rng = np.random.default_rng(seed)
    rest = [grid[i] for i in rng.permutation(len(grid)) if grid[i] not in near]
    out = []
    for pid, a, b, d in (near + rest)[: max(1, n)]:
        out.append(candidate(*pid, a, b, d, base=base))
    return out


def select(summary: dict, required: float = REQUIRED) -> tuple:
    """(name, met): among candidates within the bounds on >= required of the runs, the least
    median chatter; else the largest fraction (met False)."""
    ok = [(r["chatter_median"], c) for c, r in summary.items() if r["fraction"] >= required]
    if ok:
        return min(ok)[1], True

    def key(kv):
        ch = kv[1]["chatter_median"]
        return (kv[1]["fraction"], -(ch if math.isfinite(ch) else math.inf))

    return max(summary.items(), key=key)[0], False


def tune(
    spec: sw.Spec,
    out_dir,
    n_candidates: int = 12,
    scenarios: Optional[int] = None,
    seed: int = 0,
    address=None,
    num_cpus=None,
    batch=None,
    progress: bool = True,
) -> dict:
    """Run the search; writes DIR/candidates.md, DIR/tuned.yaml (the chosen set, with its
    certificate) and the sweep's table of every candidate."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cands = candidates(n_candidates, seed)
    rejected = [c for c in cands if not (c["certificate_ok"] and c["robust_ok"])]
    kept = [c for c in cands if c["certificate_ok"] and c["robust_ok"]]
    s = copy.deepcopy(spec)
    s.name = f"{spec.name}_tune"
    s.seed = spec.seed + 1  # other scenarios than the sweep's: the sweep validates the choice on fresh ones
    s.controllers = [c["controller"] for c in kept]
    if scenarios is not None:
        s.scenarios = int(scenarios)
    res = sw.run_sweep(s, out, address=address, num_cpus=num_cpus, batch=batch, progress=progress)
    summ = summarise(sw.read_table(res["table"]), s)
    best, met = select(summ)
    chosen = next(c for c in kept if c["controller"]["name"] == best)
    header = (
        f"# densort gains from `densort sweep tune` (docs/sweeps.md): sweep '{spec.name}', "
        f"{s.scenarios} scenarios, {len(kept)} candidates.\n"
        f"# Within the bounds on {100 * summ[best]['fraction']:.1f} % of the tuning scenarios "
        f"(required {100 * REQUIRED:g} %: {'met' if met else 'NOT met'}); median chatter "
        f"{summ[best]['chatter_median']:.4g} N m.\n"
        "# The LMI certificate (4.10) below is verified: `densort lmi verify FILE`.\n"
    )
    lmi.write_gains(out / "tuned.yaml", chosen["gains"], header)
    md = [
        f"# Robust tuning on sweep `{spec.name}`",
        "",
        f"{len(cands)} candidates, {len(rejected)} dropped before running (certificate or robust bound failed), "
        f"{len(kept)} run on {s.scenarios} scenarios each; required within the bounds on ≥ {100 * REQUIRED:g} %.",
        "",
        "| candidate | Kp / Kv / Ki | alpha × | beta × | delta | certificate | within bounds | median chatter [N m] "
        "| peak p95 [deg] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in kept:
        n = c["controller"]["name"]
        r = summ.get(n)
        k = c["knobs"]
        md.append(
            f"| {'**' + n + '**' if n == best else n} | {k['kp']:g} / {k['kv']:g} / {k['ki']:g} | "
            f"{k['alpha_scale']:g} | {k['beta_scale']:g} | {k['boundary_layer']:g} | verified | "
            f"{100 * r['fraction']:.1f} % | {r['chatter_median']:.4g} | {r['peak_p95']:.3g} |"
        )
    md += [
        "",
        f"Chosen: `{best}` ({'meets' if met else 'does NOT meet'} the {100 * REQUIRED:g} % requirement), "
        f"written to {out / 'tuned.yaml'}.",
    ]
    (out / "candidates.md").write_text("\n".join(md) + "\n")
    return {
        "best": best,
        "met": met,
        "summary": summ,
        "kept": kept,
        "rejected": rejected,
        "gains_file": out / "tuned.yaml",
        "sweep": res,
    }


# ------------------------------------------------------------------ per-joint coordinate search
# Knobs a search space may name: per joint (one value per joint chosen by that joint's own
# score) or one for the arm (the engine's boundary layer delta is one number).
PER_JOINT_KNOBS = ("beta_scale", "alpha_scale", "pid")
# saturation: delta and every joint's beta times the same factor, so every joint's gain inside
# the layer (beta_i / delta) is kept and only the level where sgn_delta saturates moves
ARM_KNOBS = ("boundary_layer", "saturation")
START = {"kp": 80.0, "kv": 80.0, "ki": 4.0, "alpha_scale": 1.0, "beta_scale": 2.0, "boundary_layer": 0.2}


def load_space(path) -> dict:
    """A per-joint search space (data/sweeps/thesis_tune.yaml documents the fields):
    {start, rounds: [{knob, options}], screen, confirm, keep}; ValueError names the field."""
    p = Path(path)
    if not p.exists() and not p.suffix:
        p = Path(data_path(f"sweeps/{path}.yaml"))
    d = sw.read_mapping(p, "search space", "{start, rounds, screen, confirm, keep}", ConfigError)
    for k in d:
        if k not in ("start", "rounds", "screen", "screen_max", "confirm", "keep", "description"):
            raise ConfigError(f"{p}: unknown field '{k}'")
    start = dict(START)
    for k, v in (d.get("start") or {}).items():
        if k not in START:
            raise ConfigError(f"{p}.start.{k}: unknown (known: {', '.join(START)})")
        start[k] = _per_joint(v, N_JOINTS, f"{p}.start.{k}").tolist() if k != "boundary_layer" else float(v)
    rounds = []
    for i, r in enumerate(d.get("rounds") or []):
        w = f"{p}.rounds[{i}]"
        if not isinstance(r, dict) or r.get("knob") not in PER_JOINT_KNOBS + ARM_KNOBS:
            raise ConfigError(f"{w}.knob: one of {', '.join(PER_JOINT_KNOBS + ARM_KNOBS)}")
        opts = r.get("options")
        if not isinstance(opts, list) or not opts:
            raise ConfigError(f"{w}.options: a non-empty list")
        if r["knob"] == "pid":
            if not all(isinstance(o, list) and len(o) == 3 for o in opts):
                raise ConfigError(f"{w}.options: [kp, kv, ki] triples")
            opts = [tuple(float(x) for x in o) for o in opts]
            for kp, kv, ki in opts:
                lmi.check_routh(kp, kv, ki)  # Routh (3.21): refused here, before anything runs
        else:
            opts = [float(o) for o in opts]
            if not all(math.isfinite(o) and o > 0 for o in opts):
                raise ConfigError(f"{w}.options: positive numbers")
        rounds.append({"knob": r["knob"], "options": opts})
    if not rounds:
        raise ConfigError(f"{p}.rounds: at least one round")
    out = {"start": start, "rounds": rounds, "path": str(p)}
    for k, dflt in (("screen", 100), ("screen_max", None), ("confirm", 300), ("keep", 3)):
        dflt = out["screen"] if dflt is None else dflt
        v = d.get(k, dflt)
        if not isinstance(v, int) or v < 1:
            raise ConfigError(f"{p}.{k}: a positive integer")
        out[k] = v
    return out


N_JOINTS = 6


def _knob_arrays(k: dict, n: int = N_JOINTS) -> dict:
    return {
        "kp": _per_joint(k["kp"], n, "kp"),
        "kv": _per_joint(k["kv"], n, "kv"),
        "ki": _per_joint(k["ki"], n, "ki"),
        "alpha_scale": _per_joint(k["alpha_scale"], n, "alpha_scale"),
        "beta_scale": _per_joint(k["beta_scale"], n, "beta_scale"),
        "boundary_layer": float(k["boundary_layer"]),
    }


def _with(knobs: dict, knob: str, value, joints) -> dict:
    """knobs with `knob` set to value on the given joints (the arm's delta: everywhere)."""
    k = {a: (b.copy() if isinstance(b, np.ndarray) else b) for a, b in _knob_arrays(knobs).items()}
    if knob == "boundary_layer":
        k["boundary_layer"] = float(value)
    elif knob == "saturation":
        k["boundary_layer"] *= float(value)
        k["beta_scale"] = k["beta_scale"] * float(value)
    elif knob == "pid":
        for j in joints:
            k["kp"][j], k["kv"][j], k["ki"][j] = value
    else:
        for j in joints:
            k[knob][j] = float(value)
    return k


def build(knobs: dict, base=None) -> dict:
    """The certified candidate of these knobs (candidate(), cached by the caller)."""
    k = _knob_arrays(knobs)
    return candidate(k["kp"], k["kv"], k["ki"], k["alpha_scale"], k["beta_scale"], k["boundary_layer"], base=base)


def certified(c: dict) -> bool:
    """A candidate runs only if (4.10) verifies with its alpha and its beta exceeds the robust bound."""
    return bool(c["certificate_ok"] and c["robust_ok"])


def joint_scores(table, name: str, bounds: dict) -> dict:
    """Per joint, over one controller's runs: the fraction where THAT joint keeps the bounds
    (no fault, every move done, peak <= bound, settled in time) and its median chatter; and
    the fraction of whole runs within the bounds and the run's median chatter."""
    d = table.to_pydict() if hasattr(table, "to_pydict") else table
    m = np.asarray(d["controller"]) == name
    if not m.any():
        raise ConfigError(f"no runs of candidate {name}")
    okrun = (
        (np.asarray(d["fault_code"], int)[m] == 0)
        & np.asarray(d["completed"], bool)[m]
        & (np.asarray(d["refused"], int)[m] == 0)
    )
    pe = np.asarray(bounds["peak_error_deg"], float)
    frac, chat = [], []
    for j in range(N_JOINTS):
        ok = (
            okrun
            & (np.asarray(d[f"peak_deg_{j + 1}"], float)[m] <= pe[j])
            & (np.asarray(d[f"settling_s_{j + 1}"], float)[m] <= bounds["settling_s"])
        )
        frac.append(float(ok.mean()))
        c = np.asarray(d[f"chatter_Nm_{j + 1}"], float)[m]
        chat.append(float(np.nanmedian(c)) if np.isfinite(c).any() else math.inf)
    ch = np.asarray(d["chatter_Nm"], float)[m]
    return {
        "joint_fraction": frac,
        "joint_chatter": chat,
        "runs": int(m.sum()),
        "fraction": float(np.asarray(d["within_bounds"], bool)[m].mean()),
        "chatter_median": float(np.nanmedian(ch)) if np.isfinite(ch).any() else math.inf,
    }


def choose_per_joint(scores: Dict[object, dict], joints) -> dict:
    """For each joint, the option whose runs keep THAT joint within the bounds most often;
    ties: the least chatter on that joint. scores: option -> joint_scores()."""
    out = {}
    for j in joints:
        out[j] = max(scores, key=lambda o: (scores[o]["joint_fraction"][j], -scores[o]["joint_chatter"][j]))
    return out


def _run(spec: sw.Spec, cands: List[dict], out: Path, n: int, seed: int, batch, progress: bool):
    s = copy.deepcopy(spec)
    s.name = f"{spec.name}_tune"
    s.seed = seed
    s.scenarios = int(n)
    s.controllers = [c["controller"] for c in cands]
    res = sw.run_sweep(s, out, batch=batch, progress=progress)
    table = sw.read_table(res["table"])
    return {c["controller"]["name"]: joint_scores(table, c["controller"]["name"], s.bounds) for c in cands}, res


def search(
    spec: sw.Spec, space: dict, out_dir, address=None, num_cpus=None, batch=None, progress: bool = True, log=print
) -> dict:
    """Coordinate search, per joint, with successive halving (docs/sweeps.md):

    1. screen (space['screen'] scenarios of seed spec.seed + 1): each round takes one knob;
       for every option, the incumbent with that option on every joint that still fails
       somewhere (a per-joint knob) is run, and each such joint takes the option that keeps
       IT within the bounds most often (then the least chatter on it); an arm knob (delta)
       takes the option with the most whole runs within the bounds. The composite is the
       next round's incumbent, run with that round's options. When the incumbent keeps
       every joint within the bounds on the screen, the screen doubles (up to
       space['screen_max'] scenarios) before the round: the search goes on where it fails.
    2. confirm (space['confirm'] scenarios of seed spec.seed + 2): the `keep` best
       composites, those screened on the most scenarios first, then by whole runs within the bounds;
    3. select: of those within the bounds on >= 99 % of the confirm scenarios, the least
       median chatter; else the largest fraction (and it says so).

    Every candidate is built by candidate() and runs only if its certificate verifies
    (certified()); the ones that do not are counted and listed, never run."""
    import ray

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = _certified_base()
    cache: Dict[str, dict] = {}
    rejected: List[dict] = []

    def make(knobs):
        try:
            c = build(knobs, base)
        except (lmi.CertificateError, lmi.GainsError) as e:  # e.g. alpha below the certified one
            rejected.append({"controller": {"name": f"knobs {knobs}"}, "reason": str(e)})
            return None
        n = c["controller"]["name"]
        if n not in cache:
            cache[n] = c
            if not certified(c):
                rejected.append(c)
        return cache[n]

    started = sw._ray_init(address, num_cpus)
    history = []  # (name, screen score) of every composite
    seed_screen, seed_confirm = spec.seed + 1, spec.seed + 2
    try:
        inc = _knob_arrays(space["start"])
        inc_c = make(inc)
        if inc_c is None or not certified(inc_c):
            raise lmi.CertificateError(f"the search's start {space['start']} is not certified")
        n_screen = space["screen"]
        screened = {}  # name -> score on the current screen set (n_screen scenarios)
        seen = {}  # name -> (screen size, score): the largest screen each candidate ran on

        def screen(cands, where):
            sc, _ = _run(spec, cands, out / where, n_screen, seed_screen, batch, progress)
            screened.update(sc)
            seen.update({k: (n_screen, v) for k, v in sc.items()})

        screen([inc_c], "screen_start")
        for r, rd in enumerate(space["rounds"]):
            knob, opts = rd["knob"], rd["options"]
            if inc_c["controller"]["name"] not in screened:  # the last round's composite
                screen([inc_c], f"screen{r}_incumbent")
            inc_s = screened[inc_c["controller"]["name"]]
            failing = [j for j in range(N_JOINTS) if inc_s["joint_fraction"][j] < 1.0]
            while not failing and n_screen < space["screen_max"]:
                # successive halving's other half: the incumbent keeps every joint within the bounds
                # on these scenarios, so the screen grows (the first ones are the same: scenario k
                # depends on (seed, k) only) until a joint fails again or the screen is at its cap
                n_screen = min(2 * n_screen, space["screen_max"])
                screened = {}
                log(f"round {r}: every joint within the bounds on the screen; screening on {n_screen} scenarios")
                screen([inc_c], f"screen{r}_n{n_screen}")
                inc_s = screened[inc_c["controller"]["name"]]
                failing = [j for j in range(N_JOINTS) if inc_s["joint_fraction"][j] < 1.0]
            cands = {}
            for o in opts:
                c = make(_with(inc, knob, o, failing))
                if c is not None and certified(c):
                    cands[o] = c
            todo = list(
                {
                    c["controller"]["name"]: c
                    for c in [inc_c, *cands.values()]
                    if c["controller"]["name"] not in screened
                }.values()
            )
            if todo:
                screen(todo, f"screen{r}")
            inc_s = screened[inc_c["controller"]["name"]]
            history.append(inc_c["controller"]["name"])
            scores = {o: screened[c["controller"]["name"]] for o, c in cands.items()}
            log(
                f"round {r} ({knob}): incumbent {inc_c['controller']['name']}: {100 * inc_s['fraction']:.1f} % "
                f"(per joint {np.round(100 * np.asarray(inc_s['joint_fraction']), 1).tolist()}), "
                f"{len(cands)} options certified, {len(opts) - len(cands)} not"
            )
            if not scores:
                continue
            if knob in ARM_KNOBS:
                best = max(scores, key=lambda o: (scores[o]["fraction"], -scores[o]["chatter_median"]))
                if scores[best]["fraction"] > inc_s["fraction"]:
                    inc = _with(inc, knob, best, [])
            else:
                pick = choose_per_joint(scores, failing)
                new = inc
                for j, o in pick.items():
                    if scores[o]["joint_fraction"][j] > inc_s["joint_fraction"][j] or (
                        scores[o]["joint_fraction"][j] == inc_s["joint_fraction"][j]
                        and scores[o]["joint_chatter"][j] < inc_s["joint_chatter"][j]
                    ):
                        new = _with(new, knob, o, [j])
                inc = new
            inc_c = make(inc)
            if inc_c is None or not certified(
                inc_c
            ):  # a composite of certified per-joint blocks is certified; checked anyway
                raise lmi.CertificateError(f"composite {inc_c['controller']['name']} is not certified")
        if inc_c["controller"]["name"] not in screened:
            screen([inc_c], "screen_final")
        history.append(inc_c["controller"]["name"])
        # the composites, those screened on the most scenarios first, then by whole runs within the bounds
        ranked = sorted(
            set(history), key=lambda n: (-seen[n][0], -seen[n][1]["fraction"], seen[n][1]["chatter_median"])
        )
        finalists = ranked[: space["keep"]]
        log(f"confirm: {finalists} on {space['confirm']} scenarios (seed {seed_confirm})")
        confirmed, _res = _run(
            spec, [cache[n] for n in finalists], out / "confirm", space["confirm"], seed_confirm, batch, progress
        )
    finally:
        if started:
            ray.shutdown()
    best, met = select(confirmed)
    chosen = cache[best]
    s = confirmed[best]
    header = (
        f"# densort gains from `densort sweep tune {spec.name} --space {Path(space['path']).stem}` (docs/sweeps.md): "
        f"per-joint coordinate search.\n"
        f"# Within the bounds on {100 * s['fraction']:.1f} % of {s['runs']} confirm scenarios (seed {seed_confirm}; "
        f"required {100 * REQUIRED:g} %: {'met' if met else 'NOT met'}); median chatter {s['chatter_median']:.4g} N m.\n"
        "# The LMI certificate (4.10) below is verified: `densort lmi verify FILE`.\n"
    )
    lmi.write_gains(out / "tuned.yaml", chosen["gains"], header)
    md = [
        f"# Per-joint robust tuning on sweep `{spec.name}`",
        "",
        f"Search space {space['path']}; screen: {space['screen']} to {n_screen} scenarios (seed {seed_screen}), confirm: "
        f"{space['confirm']} (seed {seed_confirm}); {len(cache)} candidates built, {len(rejected)} refused "
        f"(certificate or robust bound failed, never run), {len(seen)} screened.",
        "",
        "| candidate | screen scenarios | screen within | per joint [%] | median chatter [N m] | confirm within |",
        "|---|---|---|---|---|---|",
    ]
    for n, (ns, sc) in sorted(seen.items(), key=lambda kv: (-kv[1][0], -kv[1][1]["fraction"])):
        cf = f"{100 * confirmed[n]['fraction']:.1f} %" if n in confirmed else ""
        md.append(
            f"| {'**' + n + '**' if n == best else n} | {ns} | {100 * sc['fraction']:.1f} % | "
            f"{' / '.join(f'{100 * x:.3g}' for x in sc['joint_fraction'])} | {sc['chatter_median']:.4g} | {cf} |"
        )
    md += [""] + [
        f"Refused (never run): `{c['controller']['name']}`"
        + (
            f": {c['reason']}"
            if "reason" in c
            else f": certificate {'verified' if c['certificate_ok'] else 'FAILS'}, beta "
            f"{'exceeds' if c['robust_ok'] else 'does NOT exceed'} the robust bound"
        )
        for c in rejected
    ]
    md += [
        "",
        f"Chosen: `{best}` ({'meets' if met else 'does NOT meet'} the {100 * REQUIRED:g} % requirement on the "
        f"confirm scenarios), written to {out / 'tuned.yaml'}.",
    ]
    (out / "candidates.md").write_text("\n".join(md) + "\n")
    return {
        "best": best,
        "met": met,
        "screened": {k: v[1] for k, v in seen.items()},
        "confirmed": confirmed,
        "rejected": rejected,
        "gains_file": out / "tuned.yaml",
        "chosen": chosen,
        "history": history,
    }
