"""``crane reproduce [--quick] --out DIR``: run the paper's experiments and write DIR/REPORT.md.

Each finished experiment is kept in DIR/results/NAME.json (a rerun skips it); REPORT.md and results.json
are built from every result file in DIR/results of the same mode, those of experiments left out with
--only included; an experiment run again removes the figures of its earlier result that it does not draw
again (other files are left alone). One run at a time per folder: a second run into a folder in use exits
2 naming the other run's pid. Ctrl-C (exit 130) or SIGTERM (exit 143) stops every worker process before it
returns.
"""

from __future__ import annotations

import argparse
import sys
import time

from crane_rl.cli import UsageError, check_out_folder, help_text
from crane_rl.commands.arguments import int_in
from crane_rl.commands.out_folder import own_folder
from crane_rl.experiments.executors import EXECUTORS, make_executor


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce", help="reproduce the paper's experiments", description=help_text(__doc__)
    )
    parser.add_argument("--out", required=True, help="output folder (its parent must exist)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="small budgets: fewer seeds, shorter walks and trainings (REPORT.md gives each experiment's "
        "wall time)",
    )
    parser.add_argument(
        "--executor", choices=list(EXECUTORS), default="local", help="where the runs go (default local)"
    )
    parser.add_argument(
        "--address", default=None, help="Ray cluster address (only with --executor ray; default: local Ray)"
    )
    parser.add_argument(
        "--workers",
        type=int_in(1, 1024),
        default=None,
        help="processes / Ray CPUs, 1..1024 (default: the machine's cores)",
    )
    # No `choices`: the experiment list lives with the experiments, whose module imports matplotlib;
    # `run` checks the names before any work starts.
    parser.add_argument(
        "--only",
        nargs="+",
        metavar="EXPERIMENT",
        default=None,
        help="run only these experiments, named as in REPORT.md's sections (e.g. walk_flat training; an "
        "unknown name lists them all)",
    )
    parser.add_argument(
        "--policy",
        default=None,
        help="HFCDDPG-CL policy.pt for the walking tables (from `crane train-residual`; default: shipped)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    out = check_out_folder(args.out)
    if args.address is not None and args.executor != "ray":
        raise UsageError(
            f"--address is a Ray cluster address; use it with --executor ray, not {args.executor}"
        )
    from crane_rl.experiments.reproduce import EXPERIMENTS, reproduce

    names = [e.name for e in EXPERIMENTS]
    unknown = [name for name in args.only or () if name not in names]
    if unknown:
        raise UsageError(f"--only {' '.join(unknown)}: unknown experiment; valid: {', '.join(names)}")
    if args.policy is not None:
        from crane_rl.walking.residual import load_residual_policy

        load_residual_policy(args.policy)  # a bad file is a one-line error now, not after an hour
    executor = make_executor(args.executor, workers=args.workers, address=args.address)
    start = time.perf_counter()
    with own_folder(out, "reproduce"):
        reproduce(
            out, args.quick, executor, args.only, progress=sys.stderr.isatty(), residual_policy=args.policy
        )
    minutes = (time.perf_counter() - start) / 60.0
    print(f"wrote {out / 'REPORT.md'} and {out / 'results.json'} in {minutes:.1f} min")
    return 0
