"""``crane sim-bench``: real-time factor of the 1 kHz closed loop and its per-step cost split."""

from __future__ import annotations

import argparse

from crane_dynamics.benchmark import format_timing, measure_closed_loop
from crane_dynamics.io import write_json
from crane_rl.cli import help_text
from crane_rl.commands.arguments import float_in, writable_file


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("sim-bench", help="simulator speed", description=help_text(__doc__))
    parser.add_argument(
        "--sim-time",
        type=float_in(0.1, 600.0),
        default=5.0,
        help="simulated seconds per measurement, 0.1..600 (default 5)",
    )
    parser.add_argument(
        "--json", type=writable_file, default=None, help="also write the numbers to this JSON file"
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    rows = [measure_closed_loop(args.sim_time, integ) for integ in ("rk4", "semi-implicit-euler")]
    print(format_timing(rows))
    if args.json:
        write_json(args.json, {"rows": [r.as_dict() for r in rows]})
    return 0
