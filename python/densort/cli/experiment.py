"""``densort experiment``: the dissertation's experiments in simulation (docs/experiments.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from densort.control.laws import NETWORK
from densort.errors import ConfigError
from densort.sim.scenarios import scenario_path
from densort.study.catalog import EXPERIMENTS
from densort.study.experiments import run_all


def add_cli(sub) -> None:
    p = sub.add_parser("experiment", help="run the dissertation's experiments in simulation (docs/experiments.md)")
    p.add_argument(
        "name",
        help="experiment name, 'nn_vs' (both NN + VS runs), 'all' (densort's variant), or "
        "'thesis-exact' (every figure of chapters 3 and 7 under the dissertation's conditions): "
        + ", ".join(EXPERIMENTS),
    )
    p.add_argument("--scenario", default="thesis", help="scenario name (data/scenarios) or YAML path")
    p.add_argument("--out", default="out/experiments", help="output folder (a sub-folder per scenario)")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument(
        "--gains",
        default=None,
        help="gains file for the certified runs (e.g. from `densort lmi design`); default gains/certified.yaml",
    )
    p.add_argument(
        "--network",
        default=None,
        metavar="FILE",
        help=f"weight file for NN + VS (default data/{NETWORK}); beta is sized for it",
    )
    p.add_argument(
        "--half-step",
        choices=["on", "off"],
        default=None,
        help="the controller's half-step prediction (off: the textbook laws (3.1), (3.5)); default: each "
        "experiment's own (on)",
    )
    p.add_argument(
        "--beta",
        choices=["sized", "printed"],
        default="sized",
        help="the dissertation's VS law's beta: sized above the measured torque error (default) or as "
        "printed in §7.2, [2, 20, 20, 2, 6.67, 4] N m",
    )
    p.add_argument(
        "--config",
        default=None,
        metavar="YAML",
        help="thesis-exact: its configuration (default data/experiments/thesis_exact.yaml)",
    )
    p.add_argument(
        "--sync-doc",
        default=None,
        metavar="MD",
        help="thesis-exact: rewrite the generated claims block of this document (docs/experiments.md)",
    )
    p.set_defaults(func=_cli)


def _cli(args: argparse.Namespace) -> int:
    if args.name == "thesis-exact":
        from densort.study import thesis_exact

        if args.gains or args.network or args.half_step or args.scenario != "thesis" or args.beta != "sized":
            raise ConfigError(
                "thesis-exact takes its settings from its configuration (--config), "
                "not --gains/--network/--half-step/--scenario/--beta"
            )
        if args.sync_doc:
            thesis_exact.doc_block(Path(args.sync_doc).read_text())  # refuse a document without the block first
        out = thesis_exact.run(
            Path(args.out) / "thesis_exact", config=args.config, figures=not args.no_figures, sync=args.sync_doc
        )
        print((out / "claims.md").read_text())
        print(
            f"wrote {out / 'claims.md'}, {out / 'claims.json'}, {out / 'metrics.csv'}"
            + ("" if args.no_figures else " and the figures")
        )
        return 0
    if args.config or args.sync_doc:
        raise ConfigError("--config and --sync-doc go with thesis-exact")
    if args.network is not None and not Path(args.network).is_file():
        raise ConfigError(f"--network {args.network}: no such file")
    names = (
        list(EXPERIMENTS) if args.name == "all" else ["nn_vs_2s", "nn_vs_10s"] if args.name == "nn_vs" else [args.name]
    )
    for n in names:
        if n not in EXPERIMENTS:
            raise ConfigError(f"unknown experiment '{n}'; choose from {', '.join(EXPERIMENTS)} or 'all'")
    scenario_path(args.scenario)
    out = run_all(
        names,
        args.scenario,
        Path(args.out) / Path(args.scenario).stem,
        figures=not args.no_figures,
        gains=args.gains,
        network=args.network,
        half_step=None if args.half_step is None else args.half_step == "on",
        beta=args.beta,
    )
    print((out / "metrics.md").read_text())
    print(f"wrote {out / 'metrics.md'}, {out / 'metrics.csv'}" + ("" if args.no_figures else " and figures"))
    return 0
