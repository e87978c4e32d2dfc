"""``crane train-residual``: train the swing-leg residual in the closed-loop walking simulator (HFCDDPG-CL).

Writes ``policy.pt``, ``checkpoint.pt``, ``curve.csv`` and ``summary.json`` to ``--out``; rerunning the same
command resumes from ``checkpoint.pt`` (a larger ``--decisions`` continues a finished run). Use the policy
with ``crane walk --controller hfcddpg-cl --policy OUT/policy.pt``. One run at a time per folder: a second
run into a folder in use exits 2 naming the other run's pid.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from crane_rl.cli import check_out_folder, help_text
from crane_rl.commands.arguments import add_set_option, apply_overrides, int_in, seed
from crane_rl.commands.out_folder import own_folder


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``crane train-residual``."""
    parser = subparsers.add_parser(
        "train-residual",
        help="train the swing-leg residual (CDDPG layer) in the closed-loop walking simulator",
        description=help_text(__doc__),
    )
    parser.add_argument(
        "--seed", type=seed, default=0, help="random seed, >= 0 (same seed -> same numbers; default 0)"
    )
    parser.add_argument(
        "--decisions",
        type=int_in(1, 10_000_000),
        default=30_000,
        help="policy decisions (100 Hz env steps) to train for, 1..1e7 (default 30000)",
    )
    parser.add_argument(
        "--episode-steps",
        type=int_in(3, 1000),
        default=10,
        help="touchdowns per training walk (2 start-up steps), 3..1000 (default 10)",
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder (its parent must exist)")
    add_set_option(
        parser, "crane_rl.closed_loop.residual_training.ResidualTrainConfig", "noise_std_fraction=0.1"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Validate the arguments, train, print the summary's key numbers."""
    out = check_out_folder(args.out)
    from crane_rl.closed_loop.residual_training import ResidualTrainConfig, train_residual

    config = ResidualTrainConfig(
        seed=args.seed, total_decisions=args.decisions, episode_steps=args.episode_steps
    )
    config = apply_overrides(config, args.set)
    with own_folder(out, "train-residual"):
        result = train_residual(config, out, progress=None if not args.quiet else False)
    keys = ("seed", "decisions", "episodes", "falls_during_training", "first_fifth", "last_fifth")
    print(json.dumps({k: result.summary[k] for k in keys}))
    print(f"wrote {out}/policy.pt, curve.csv, summary.json")
    return 0
