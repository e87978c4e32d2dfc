"""``crane train``: train CDDPG or the conventional DDPG on the deviation task (paper §3.3, §4.2).

Writes ``policy.pt``, ``checkpoint.pt``, ``curve.csv``, ``curve.png`` (episode return against environment
steps) and ``summary.json`` to ``--out``, each atomically; rerunning the same command resumes from
``checkpoint.pt``. Progress: a bar on a terminal, else (a log file) one line every tenth of ``--steps``
on stderr; at the end a rounded summary on stdout (``summary.json`` keeps every digit). One run at a time
per folder: a second run into a folder in use exits 2 naming the other run's pid.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from crane_rl.cli import check_out_folder, help_text
from crane_rl.commands.arguments import add_set_option, apply_overrides, float_in, int_in, seed
from crane_rl.commands.out_folder import own_folder
from crane_rl.learning.choices import MAX_DEVIATION_RAD, METHODS, TRAINING_STATES


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``crane train``."""
    parser = subparsers.add_parser(
        "train",
        help="train CDDPG or conventional DDPG on the swing-leg deviation task",
        description=help_text(__doc__),
    )
    parser.add_argument(
        "--method",
        choices=METHODS,
        default="cddpg",
        help="cddpg: actor with the eq. 16-17 constraint layer; ddpg: terminate on violation",
    )
    parser.add_argument(
        "--state",
        type=int,
        choices=TRAINING_STATES,
        default=1,
        help="training state = quadrant of the initial (hip, knee) deviation (Fig. 7 a-d)",
    )
    parser.add_argument(
        "--seed", type=seed, default=0, help="random seed, >= 0 (same seed -> same numbers; default 0)"
    )
    parser.add_argument(
        "--steps",
        type=int_in(1, 10_000_000),
        default=5000,
        help="environment steps to train for, 1..1e7 (default 5000)",
    )
    parser.add_argument(
        "--out", type=Path, required=True, help="output folder (its parent must exist; rerun to resume)"
    )
    parser.add_argument(
        "--e-max",
        type=float_in(0.0, MAX_DEVIATION_RAD, lo_open=True),
        nargs=2,
        metavar=("HIP", "KNEE"),
        default=None,
        help=f"largest initial deviation |e_max| [rad], each in (0, {MAX_DEVIATION_RAD}] (default 0.3 0.4; "
        "also the bound)",
    )
    add_set_option(parser, "crane_rl.learning.training.TrainConfig", "gamma=0.95")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or progress lines")
    parser.set_defaults(run=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Validate the arguments, train, print the summary's key numbers."""
    out = check_out_folder(args.out)
    # The settings first (numpy only): a bad --set is refused before torch and TorchRL are imported.
    from crane_rl.learning.configs import DeviationEnvConfig, TrainConfig

    env = DeviationEnvConfig() if args.e_max is None else DeviationEnvConfig(e_max_rad=tuple(args.e_max))
    config = TrainConfig(
        method=args.method, state=args.state, seed=args.seed, total_steps=args.steps, env=env
    )
    config = apply_overrides(config, args.set)
    from crane_rl.commands.train_output import ProgressLines, summary_lines, write_curve_png
    from crane_rl.learning.training import train

    # A terminal shows tqdm's bar; a log (stderr not a terminal) gets a line every tenth of the budget.
    lines = None if args.quiet or sys.stderr.isatty() else ProgressLines("crane train")
    with own_folder(out, "train"):
        result = train(config, out, progress=None if not args.quiet else False, on_progress=lines)
        write_curve_png(out / "curve.png", result.curve, result.summary)
    for line in summary_lines(result.summary):
        print(line)
    print(f"wrote {out}/policy.pt, checkpoint.pt, curve.csv, curve.png, summary.json")
    return 0
