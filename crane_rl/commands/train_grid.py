"""``crane train-grid``: the Fig. 7–9 grid, CDDPG against DDPG over training states × seeds, with the
convergence-ratio table (each run's files under ``--out``, resumable). One run at a time per folder: a
second run into a folder in use exits 2 naming the other run's pid.
"""

from __future__ import annotations

import argparse
from contextlib import nullcontext
from pathlib import Path

from crane_rl.cli import check_out_folder, help_text
from crane_rl.commands.arguments import int_in
from crane_rl.commands.out_folder import own_folder
from crane_rl.learning.choices import TRAINING_STATES


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "train-grid",
        help="train CDDPG and DDPG over states x seeds and print the Fig. 7 ratio table",
        description=help_text(__doc__),
    )
    parser.add_argument(
        "--steps", type=int_in(1, 10_000_000), default=5000, help="env steps per run, 1..1e7 (default 5000)"
    )
    parser.add_argument(
        "--seeds", type=int_in(1, 100), default=5, help="seeds 0..N-1 per cell, N in 1..100 (default 5)"
    )
    parser.add_argument(
        "--states",
        type=int,
        nargs="+",
        choices=TRAINING_STATES,
        default=list(TRAINING_STATES),
        help="training states: quadrants of the initial (hip, knee) deviation, Fig. 7 a-d (default 1 2 3 4)",
    )
    parser.add_argument(
        "--workers",
        type=int_in(0, 64),
        default=2,
        help="processes, 0..64; 0 = serial in this process (default 2)",
    )
    parser.add_argument("--out", type=Path, default=None, help="run folders (default: in memory only)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from crane_rl.experiments.executors import LocalProcessExecutor, SerialExecutor
    from crane_rl.experiments.training_experiment import run_grid

    out = None if args.out is None else check_out_folder(args.out)
    executor = SerialExecutor() if args.workers == 0 else LocalProcessExecutor(args.workers)
    with own_folder(out, "train-grid") if out is not None else nullcontext():
        grid = run_grid(
            states=args.states,
            seeds=range(args.seeds),
            total_steps=args.steps,
            out_dir=out,
            executor=executor,
            desc="training",
        )
    print(grid.table())
    return 0
