"""``crane reproduce [--quick] --out DIR``: run the paper's experiments and write DIR/REPORT.md."""

from __future__ import annotations

import argparse
import sys

from crane_rl.cli import check_out_folder
from crane_rl.executors import EXECUTORS, make_executor


def add_parser(subparsers) -> None:
    from crane_rl.reproduce import EXPERIMENTS

    parser = subparsers.add_parser("reproduce", help="reproduce the paper's experiments", description=__doc__)
    parser.add_argument("--out", required=True, help="output folder (its parent must exist)")
    parser.add_argument("--quick", action="store_true", help="small budgets (< 10 min on 2 cores)")
    parser.add_argument("--executor", choices=list(EXECUTORS), default="local")
    parser.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    parser.add_argument("--workers", type=int, default=None, help="processes / Ray CPUs")
    parser.add_argument(
        "--only",
        nargs="+",
        choices=[e.name for e in EXPERIMENTS],
        default=None,
        help="run only these experiments",
    )
    parser.add_argument(
        "--policy",
        default=None,
        help="HFCDDPG-CL policy.pt for the walking tables (from `crane train-residual`; default: shipped)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from crane_rl.reproduce import reproduce

    out = check_out_folder(args.out)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.policy is not None:
        from crane_rl.residual import load_residual_policy

        load_residual_policy(args.policy)  # a bad file is a one-line error now, not after an hour
    executor = make_executor(args.executor, workers=args.workers, address=args.address)
    reproduce(out, args.quick, executor, args.only, progress=sys.stderr.isatty(), residual_policy=args.policy)
    print(f"wrote {out / 'REPORT.md'} and {out / 'results.json'}")
    return 0
