"""``densort sweep``: Monte-Carlo sweeps, replay, tuning and maps (docs/sweeps.md)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from densort.errors import ConfigError
from densort.study import sweep as sw
from densort.study.sweep import NONDETERMINISTIC, Spec, load_spec, read_table, replay, run_sweep, spec_path
from densort.study.sweep_maps import write_maps
from densort.study.sweep_tune import load_space, search, tune


# ------------------------------------------------------------------ CLI
def add_cli(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="Monte-Carlo robustness sweep of the engine on Ray (docs/sweeps.md): "
        "SWEEP.yaml | replay RUN_ID | tune SWEEP.yaml | maps DIR",
    )
    p.add_argument("what", help="a sweep spec (YAML), or 'replay', 'tune', 'maps'")
    p.add_argument("arg", nargs="?", help="replay: RUN_ID; tune: SWEEP.yaml; maps: the sweep's folder")
    p.add_argument("--out", default=None, help="output folder (default out/sweeps/NAME)")
    p.add_argument("--dir", default=None, help="replay: the sweep's folder (default out/sweeps/NAME of the run id)")
    p.add_argument("--address", default=None, help="join this Ray cluster (e.g. 'auto'); default: start one in-process")
    p.add_argument("--num-cpus", type=int, default=None, help="in-process Ray: CPUs to use (default: all)")
    p.add_argument("--batch", type=int, default=None, help="runs per Ray task (default: see docs/sweeps.md)")
    p.add_argument("--scenarios", type=int, default=None, help="override the spec's number of scenarios")
    p.add_argument("--candidates", type=int, default=None, help="tune: number of candidate gain sets (the grid)")
    p.add_argument(
        "--space",
        default=None,
        help="tune: a per-joint search space (YAML, or a name in densort's "
        "data/sweeps, e.g. thesis_tune): coordinate search, docs/sweeps.md",
    )
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_cli)


def _cli(args: argparse.Namespace) -> int:
    if args.what == "replay":
        if not args.arg:
            raise ConfigError("sweep replay: give a RUN_ID")
        r = replay(args.arg, args.dir)
        row = r["row"]
        print(
            f"{args.arg}: max peak {row['max_peak_deg']:.4f} deg, max settling {row['max_settling_s']:.3f} s, "
            f"chatter {row['chatter_Nm']:.4g} N m, fault {row['fault_code']}, end state {row['end_state']}, "
            f"within bounds {row['within_bounds']}"
        )
        if r["recorded"] is None:
            print("no recorded row to compare with (results.parquet missing or without this run)")
            return 0
        if r["differences"]:
            print("REPLAY DIFFERS from the recorded row:\n  " + "\n  ".join(r["differences"]))
            return 1
        print(f"replayed bit for bit: every one of {len(r['recorded']) - len(NONDETERMINISTIC)} recorded columns equal")
        return 0
    if args.what == "tune":
        return cli_tune(args)
    if args.what == "maps":
        d = Path(args.arg or "")
        spec = Spec.from_json(json.loads((d / "spec.json").read_text()))
        md = write_maps(read_table(d / "results.parquet"), spec, d)
        print(md.read_text())
        return 0
    spec = load_spec(spec_path(args.what), args.scenarios)
    out = Path(args.out) if args.out else Path("out/sweeps") / spec.name
    print(
        f"sweep {spec.name}: {spec.scenarios} scenarios x {len(spec.controllers)} controllers = {spec.runs} runs "
        f"-> {out}",
        file=sys.stderr,
    )
    res = run_sweep(
        spec, out, address=args.address, num_cpus=args.num_cpus, batch=args.batch, progress=not args.no_progress
    )
    print(
        f"{res['rows']} runs in {res['wall_s']:.1f} s on {res['cpus']} CPUs ({res['tasks']} tasks of {res['batch']}; "
        f"{res['rows'] / res['wall_s']:.2f} runs/s), {res['duplicates']} duplicates dropped; table {res['table']}"
    )
    md = write_maps(read_table(res["table"]), spec, out)
    print(md.read_text())
    return 0


def cli_tune(args: argparse.Namespace) -> int:
    if not args.arg:
        raise ConfigError("sweep tune: give a sweep spec (SWEEP.yaml)")
    spec = sw.load_spec(sw.spec_path(args.arg))
    if getattr(args, "space", None):
        space = load_space(args.space)
        if args.scenarios:
            space["screen"] = int(args.scenarios)
        out = Path(args.out) if args.out else Path("out/sweeps") / f"{spec.name}_tune_per_joint"
        r = search(
            spec,
            space,
            out,
            address=args.address,
            num_cpus=args.num_cpus,
            batch=args.batch,
            progress=not args.no_progress,
            log=lambda m: print(m, file=sys.stderr, flush=True),
        )
        print((out / "candidates.md").read_text())
        return 0 if r["met"] else 1
    out = Path(args.out) if args.out else Path("out/sweeps") / f"{spec.name}_tune"
    r = tune(
        spec,
        out,
        n_candidates=args.candidates or 12,
        scenarios=args.scenarios,
        address=args.address,
        num_cpus=args.num_cpus,
        batch=args.batch,
        progress=not args.no_progress,
    )
    print((out / "candidates.md").read_text())
    return 0 if r["met"] else 1
