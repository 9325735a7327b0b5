"""``densort nn``: collect, train and evaluate neural inverse dynamics (docs/nn.md)."""

from __future__ import annotations

import json
from pathlib import Path

from densort.errors import ConfigError
from densort.nn import (
    collect,
    collect_from_log,
    collect_sweep,
    concat_datasets,
    evaluate,
    export,
    load_dataset,
    save_dataset,
    train,
)


# ---------------------------------------------------------------- command line
def add_cli(sub) -> None:
    p = sub.add_parser("nn", help="neural-network inverse dynamics: collect | train | eval")
    s2 = p.add_subparsers(dest="nn_command", required=True)
    c = s2.add_parser("collect", help="excitation runs on the simulated plant, or engine logs -> dataset (.npz)")
    c.add_argument("-o", "--output", required=True)
    c.add_argument("--from-log", nargs="+", metavar="LOG", help="engine logs (lcm-logger files) instead of the plant")
    c.add_argument("--scenario", default="thesis")
    c.add_argument("--seconds", type=float, default=150.0, help="length of the random-moves run [s]")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument(
        "--sweep",
        action="store_true",
        help="the dissertation's data instead (§7.3.1): its ~18 s joint sweep alone, at 1 kHz",
    )
    c.add_argument("--reverse", action="store_true", help="with --sweep: the sweep backwards (held-out data)")
    c.set_defaults(func=_cli_collect)
    t = s2.add_parser("train", help="train a network on datasets -> weight file (.json)")
    t.add_argument("dataset", nargs="+", help="one or more .npz datasets (concatenated, each with its own splits)")
    t.add_argument("-o", "--output", required=True)
    t.add_argument(
        "--arch", default=None, choices=["default", "thesis", "rigid"], help="default: 'default', or the --init file's"
    )
    t.add_argument(
        "--init",
        default=None,
        metavar="WEIGHTS",
        help="warm start: fine-tune this weight file (default or rigid) on the data; keeps its "
        "architecture, width and normalisation, and is never worse on the validation split",
    )
    t.add_argument(
        "--lr",
        type=float,
        default=None,
        help="Adam's initial learning rate (default per architecture; a tenth of it with --init)",
    )
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--epochs", type=int, default=None)
    t.add_argument("--width", type=int, default=64, help="rigid: hidden units per layer")
    t.add_argument(
        "--q-joints",
        type=lambda v: [int(x) - 1 for x in v.split(",")],
        default=None,
        metavar="J,J,...",
        help="rigid: joints (1-based) whose angle the net sees; default 2,3,4,5,6 (joint 1 is vertical)",
    )
    t.add_argument(
        "--method",
        default="gd",
        choices=["gd", "lm"],
        help="thesis: gradient descent at the dissertation's learning rates (gd) or Levenberg-Marquardt (lm)",
    )
    t.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: 1 for thesis, 2 otherwise)")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(func=_cli_train)
    e = s2.add_parser("eval", help="R and RMS per joint on the test split (C++ inference)")
    e.add_argument("weights")
    e.add_argument("dataset")
    e.add_argument("--all", action="store_true", help="every sample (a dataset the net never saw)")
    e.set_defaults(func=_cli_eval)


def _cli_collect(args) -> int:
    if args.reverse and not args.sweep:
        raise ConfigError("--reverse goes with --sweep")
    if args.from_log:
        data = collect_from_log(args.from_log, seed=args.seed)
    elif args.sweep:
        data = collect_sweep(args.scenario, reverse=args.reverse)
    else:
        data = collect(args.scenario, seconds_random=args.seconds, seed=args.seed)
    save_dataset(args.output, data)
    print(
        f"wrote {args.output}: {len(data['split'])} samples "
        f"(train {int((data['split'] == 0).sum())}, val {int((data['split'] == 1).sum())}, test {int((data['split'] == 2).sum())})"
    )
    return 0


def _cli_train(args) -> int:
    data = concat_datasets([load_dataset(p) for p in args.dataset])
    if args.arch is None:
        args.arch = json.loads(Path(args.init).read_text()).get("architecture", "default") if args.init else "default"
    w = train(
        data,
        args.arch,
        args.seed,
        args.epochs,
        args.quiet,
        width=args.width,
        q_joints=args.q_joints,
        method=args.method,
        init=args.init,
        lr=args.lr,
        threads=args.threads,
    )
    export(w, args.output)
    print(
        f"trained '{args.arch}'"
        + (f" ({args.method})" if args.arch == "thesis" else "")
        + (f", from {args.init}," if args.init else "")
        + f" in {w['training_seconds']:.1f} s; wrote {args.output}"
    )
    if args.arch == "thesis":
        for net in w["networks"]:
            t = net["training"]
            print(
                f"  net for joints {[j + 1 for j in net['outputs']]}: pooled R on its training data "
                f"{t['pooled_R_train']:.5f} after {t['epochs']} epochs"
            )
    # the held-out (test) split; a dataset without one (the sweep) is evaluated whole: the training data
    held = bool((data["split"] == 2).any())
    _print_eval(
        evaluate(args.output, data, 2 if held else None),
        "held-out samples" if held else "samples, all of them training data (the dataset has no test split)",
    )
    return 0


def _print_eval(r, what: str = "held-out samples") -> None:
    print(f"{r['samples']} {what}:")
    print("  joint     R         RMS [N m]")
    for j in range(6):
        print(f"  {j + 1}     {r['R'][j]:.5f}   {r['rms'][j]:.4f}")
    if len(r["pooled"]) > 1:
        print(
            "  pooled over each network's outputs: "
            + ", ".join(f"joints {p['joints']} R = {p['R_pooled']:.5f}" for p in r["pooled"])
        )


def _cli_eval(args) -> int:
    _print_eval(
        evaluate(args.weights, load_dataset(args.dataset), None if args.all else 2),
        "samples (every split)" if args.all else "held-out samples",
    )
    return 0
