"""``crane walk-table``: every terrain of the tables × the chosen controllers at N steps, one markdown row per
run (walked, foothold error, misplaced share, SAME, and the contact figures: pulls, smallest normal force,
largest friction ratio, fastest joint); ``docs/walker.md`` ("Settings from the command line") and
``docs/mujoco.md`` (its ``--engine``) describe it.

``--engine mujoco`` runs every cell in MuJoCo instead; ``--engine both`` runs it in both and adds, beside
crane's columns, whether it walks in MuJoCo and MuJoCo's speed, step length and foothold error next to
crane's (``--set mujoco.KEY=VALUE`` sets the MuJoCo engine's settings).
"""

from __future__ import annotations

import argparse

# Only light modules at the top: `crane --help` builds this parser without numpy, Pinocchio or torch.
from crane_dynamics.choices import CONTACT_MODELS, PHYSICS_CHECKS
from crane_rl.cli import RawDescriptionHelpFormatter, UsageError, help_text
from crane_rl.commands.arguments import MAX_SEED, add_set_option, float_in, int_in, walk_overrides
from crane_rl.walking.choices import CONTROLLERS, ENGINES, WALK_LIMITS, WALKER_PRESET_NAMES

#: ``--engine`` choices: either engine, or both side by side.
TABLE_ENGINES = (*ENGINES, "both")


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "walk-table",
        help="walk every terrain of the tables with each controller; print a markdown table",
        description=help_text(__doc__),
        formatter_class=RawDescriptionHelpFormatter,
    )
    lo, hi = WALK_LIMITS["steps"]
    parser.add_argument(
        "--steps",
        type=int_in(int(lo), int(hi)),
        default=20,
        help=f"touchdowns per run, {lo:g}..{hi:g} (default 20)",
    )
    parser.add_argument(
        "--controllers",
        default="pd,hf",
        help=f"comma-separated, from {', '.join(CONTROLLERS)} (default pd,hf)",
    )
    parser.add_argument(
        "--seeds",
        default="0",
        help="comma-separated seeds of the random-stones layouts (and, with --init-noise, of every cell's "
        "start perturbation), >= 0 (default 0)",
    )
    lo_noise, hi_noise = WALK_LIMITS["init_noise_rad"]
    parser.add_argument(
        "--init-noise",
        type=float_in(lo_noise, hi_noise),
        default=0.0,
        help="std of each run's seeded perturbation of the start pose (torso lean, stance knee) [rad], in "
        f"[{lo_noise:g}, {hi_noise:g}]; above 0 every cell runs once per --seeds (default 0)",
    )
    parser.add_argument("--jobs", type=int_in(1, 64), default=2, help="worker processes, 1..64 (default 2)")
    parser.add_argument(
        "--preset",
        choices=list(WALKER_PRESET_NAMES),
        default="default",
        help="walker preset (default: default)",
    )
    parser.add_argument(
        "--physics-checks",
        choices=list(PHYSICS_CHECKS),
        default="stop",
        help="stop: a pull, slip or over-speed ends the run; record: count them (default: stop)",
    )
    parser.add_argument(
        "--contact-model",
        choices=list(CONTACT_MODELS),
        default="frictional",
        help="frictional: contact modes per foot; pinned: the paper's pinned stance foot "
        "(default: frictional)",
    )
    parser.add_argument(
        "--engine",
        choices=list(TABLE_ENGINES),
        default="crane",
        help="crane: crane's own simulator; mujoco: the same walkers in MuJoCo (needs the mujoco "
        "package); both: each cell in both, MuJoCo's walk, speed, step length and foothold error beside "
        "crane's (default crane)",
    )
    add_set_option(
        parser, "crane_rl.walking.walker_config.WalkerConfig, on top of --preset", "contact.friction_mu=0.6"
    )
    parser.set_defaults(run=run)


def _list(option: str, text: str, parse, valid) -> list:
    items = [item.strip() for item in text.split(",") if item.strip()]
    try:
        values = [parse(item) for item in items]
    except ValueError:
        values = []
    if not values or not all(valid(v) for v in values):
        raise UsageError(f"{option} {text!r}: expected a comma-separated list of {valid.__doc__}")
    return values


def run(args: argparse.Namespace) -> int:
    def controller(name: str) -> bool:
        """controllers from pd, hf, hfcddpg, hfcddpg-cl"""
        return name in CONTROLLERS

    def seed(value: int) -> bool:
        """seeds in [0, 2**32 - 1]"""
        return 0 <= value <= MAX_SEED

    from crane_rl.commands.walk import split_mujoco_settings
    from crane_rl.experiments.walk_table import print_table
    from crane_rl.walking.walker_config import WALKER_PRESETS

    pairs, mujoco = split_mujoco_settings(args.set)
    if args.engine != "crane":
        from crane_rl.walking.mujoco_engine import require_mujoco

        require_mujoco()  # one line naming the extra, before any work
    elif mujoco:
        raise UsageError("--set mujoco.*: MuJoCo settings apply to --engine mujoco or both only")
    return print_table(
        args.steps,
        _list("--controllers", args.controllers, str, controller),
        _list("--seeds", args.seeds, int, seed),
        args.jobs,
        args.preset,
        args.physics_checks,
        *walk_overrides(WALKER_PRESETS[args.preset](), pairs),
        contact_model=args.contact_model,
        engine=args.engine,
        mujoco=mujoco,
        init_noise_rad=args.init_noise,
    )
