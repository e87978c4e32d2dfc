"""``crane sim-bench``: real-time factor of the 1 kHz closed loop and its per-step cost split."""

from __future__ import annotations

import argparse

from crane_dynamics.benchmark import format_timing, measure_closed_loop
from crane_dynamics.io import write_json


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("sim-bench", help="simulator speed", description=__doc__)
    parser.add_argument("--sim-time", type=float, default=5.0, help="simulated seconds per measurement")
    parser.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if not args.sim_time > 0:
        raise ValueError(f"--sim-time must be > 0, got {args.sim_time}")
    rows = [measure_closed_loop(args.sim_time, integ) for integ in ("rk4", "semi-implicit-euler")]
    print(format_timing(rows))
    if args.json:
        write_json(args.json, {"rows": [r.as_dict() for r in rows]})
    return 0
