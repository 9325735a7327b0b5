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
"""
from __future__ import annotations

import argparse
import copy
import json
import math
from pathlib import Path
from typing import List, Optional

import numpy as np

from . import sweep as sw

# the search grid (every joint the same); (kp, kv, ki) with kp kv > ki (Routh (3.21))
PID_GRID = [(80.0, 80.0, 4.0), (100.0, 20.0, 50.0), (225.0, 30.0, 250.0), (400.0, 40.0, 400.0),
            (400.0, 40.0, 2000.0), (900.0, 60.0, 900.0)]
ALPHA_SCALE = [1.0, 2.0, 4.0]
BETA_SCALE = [1.0, 1.5, 2.0, 4.0, 8.0]
LAYER = [0.02, 0.05, 0.1, 0.2, 0.4]
DECAY_RATE = 0.5
REQUIRED = 0.99


def _certified_base():
    from . import data_path, lmi

    return lmi.read_certificate(data_path("gains/certified.yaml"))


def candidate(kp: float, kv: float, ki: float, alpha_scale: float, beta_scale: float, layer: float, base=None) -> dict:
    """A candidate: the gains (as a sweep controller entry) and its certificate, verified."""
    from . import lmi

    base = base or _certified_base()
    n = len(base.kp)
    cert = lmi.design_arm([kp] * n, [kv] * n, [ki] * n, decay_rate=DECAY_RATE, per_joint=True)
    # alpha >= the certified one keeps (4.10); a well-damped PID needs none (alpha_c = 0), so the
    # factor applies to the larger of alpha_c and the certified file's alpha
    alpha = np.maximum(cert.alpha, np.asarray(base.alpha, float)) * float(alpha_scale)
    v = lmi.verify(cert.P, cert.F, alpha, cert.A, cert.B, cert.decay_rate)
    beta = np.asarray(base.beta, float) * float(beta_scale)
    robust = copy.deepcopy(base.robust) if base.robust else None
    wb = np.asarray(robust["w_bound"], float) if robust and "w_bound" in robust else None
    robust_ok = bool(wb is not None and (beta > wb).all())
    gains = lmi.certificate_to_gains(cert, [kp] * n, [kv] * n, [ki] * n, beta, boundary_layer=layer,
                                     alpha_applied=alpha, injection="model", robust=robust)
    name = f"pid{kp:g}_{kv:g}_{ki:g}_a{alpha_scale:g}_b{beta_scale:g}_d{layer:g}".replace(".", "p")
    ctrl = {"name": name, "controller": "ctpid_vs",
            "pid": {"kp": [float(kp)] * n, "kv": [float(kv)] * n, "ki": [float(ki)] * n},
            "vs": {"F": lmi.joint_rows(cert.F, n).tolist(), "alpha": alpha.tolist(), "beta": beta.tolist(),
                   "boundary_layer": float(layer), "injection": "model"},
            "gains_file": ""}
    return {"controller": ctrl, "gains": gains, "verdict": v, "certificate_ok": bool(v.ok), "robust_ok": robust_ok,
            "knobs": {"kp": kp, "kv": kv, "ki": ki, "alpha_scale": alpha_scale, "beta_scale": beta_scale,
                      "boundary_layer": layer}}


def candidates(n: int, seed: int = 0) -> List[dict]:
    """The certified gains' neighbourhood first (its PID and alpha, every beta factor, delta 0.1
    and 0.2: the certified set itself among them), then the rest of the n drawn from the grid."""
    base = _certified_base()
    grid = [(p, a, b, d) for p in PID_GRID for a in ALPHA_SCALE for b in BETA_SCALE for d in LAYER]
    near = [((80.0, 80.0, 4.0), 1.0, b, d) for d in (0.2, 0.1) for b in BETA_SCALE]
    rng = np.random.default_rng(seed)
    rest = [grid[i] for i in rng.permutation(len(grid)) if grid[i] not in near]
    out = []
    for (pid, a, b, d) in (near + rest)[:max(1, n)]:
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


def tune(spec: sw.Spec, out_dir, n_candidates: int = 12, scenarios: Optional[int] = None, seed: int = 0,
         address=None, num_cpus=None, batch=None, progress: bool = True) -> dict:
    """Run the search; writes DIR/candidates.md, DIR/tuned.yaml (the chosen set, with its
    certificate) and the sweep's table of every candidate."""
    from . import lmi
    from .sweep_maps import summarise

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cands = candidates(n_candidates, seed)
    rejected = [c for c in cands if not (c["certificate_ok"] and c["robust_ok"])]
    kept = [c for c in cands if c["certificate_ok"] and c["robust_ok"]]
    s = copy.deepcopy(spec)
    s.name = f"{spec.name}_tune"
    s.seed = spec.seed + 1      # other scenarios than the sweep's: the sweep validates the choice on fresh ones
    s.controllers = [c["controller"] for c in kept]
    if scenarios is not None:
        s.scenarios = int(scenarios)
    res = sw.run_sweep(s, out, address=address, num_cpus=num_cpus, batch=batch, progress=progress)
    summ = summarise(sw.read_table(res["table"]), s)
    best, met = select(summ)
    chosen = next(c for c in kept if c["controller"]["name"] == best)
    header = (f"# densort gains from `densort sweep tune` (docs/sweeps.md): sweep '{spec.name}', "
              f"{s.scenarios} scenarios, {len(kept)} candidates.\n"
              f"# Within the bounds on {100 * summ[best]['fraction']:.1f} % of the tuning scenarios "
              f"(required {100 * REQUIRED:g} %: {'met' if met else 'NOT met'}); median chatter "
              f"{summ[best]['chatter_median']:.4g} N m.\n"
              "# The LMI certificate (4.10) below is verified: `densort lmi verify FILE`.\n")
    lmi.write_gains(out / "tuned.yaml", chosen["gains"], header)
    md = [f"# Robust tuning on sweep `{spec.name}`", "",
          f"{len(cands)} candidates, {len(rejected)} dropped before running (certificate or robust bound failed), "
          f"{len(kept)} run on {s.scenarios} scenarios each; required within the bounds on ≥ {100 * REQUIRED:g} %.", "",
          "| candidate | Kp / Kv / Ki | alpha × | beta × | delta | certificate | within bounds | median chatter [N m] "
          "| peak p95 [deg] |", "|---|---|---|---|---|---|---|---|---|"]
    for c in kept:
        n = c["controller"]["name"]
        r = summ.get(n)
        k = c["knobs"]
        md.append(f"| {'**' + n + '**' if n == best else n} | {k['kp']:g} / {k['kv']:g} / {k['ki']:g} | "
                  f"{k['alpha_scale']:g} | {k['beta_scale']:g} | {k['boundary_layer']:g} | verified | "
                  f"{100 * r['fraction']:.1f} % | {r['chatter_median']:.4g} | {r['peak_p95']:.3g} |")
    md += ["", f"Chosen: `{best}` ({'meets' if met else 'does NOT meet'} the {100 * REQUIRED:g} % requirement), "
           f"written to {out / 'tuned.yaml'}."]
    (out / "candidates.md").write_text("\n".join(md) + "\n")
    return {"best": best, "met": met, "summary": summ, "kept": kept, "rejected": rejected,
            "gains_file": out / "tuned.yaml", "sweep": res}


def cli_tune(args: argparse.Namespace) -> int:
    if not args.arg:
        raise ValueError("sweep tune: give a sweep spec (SWEEP.yaml)")
    spec = sw.load_spec(sw.spec_path(args.arg))
    out = Path(args.out) if args.out else Path("out/sweeps") / f"{spec.name}_tune"
    r = tune(spec, out, n_candidates=args.candidates or 12, scenarios=args.scenarios, address=args.address,
             num_cpus=args.num_cpus, batch=args.batch, progress=not args.no_progress)
    print((out / "candidates.md").read_text())
    return 0 if r["met"] else 1
