"""``crane ik-bench``: benchmark every IK method, pink and the FK + Jacobian floor on CRANE and Bolt."""

from __future__ import annotations

import argparse

from crane_rl.commands.arguments import int_in, seed, writable_file


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``ik-bench`` and its options."""
    parser = subparsers.add_parser(
        "ik-bench",
        help="benchmark the IK methods (timings, limit violations, accuracy against the closed-form oracle)",
        description="Median µs per step and per solve, max limit violation, max error against the "
        "closed-form oracle and converged fraction for every IK method, pink and the Pinocchio "
        "FK + Jacobian floor, on CRANE's swing leg and on Bolt's sagittal leg. The same seeded targets "
        "for every method: 8 in 10 reachable, 2 in 10 not (the knee past its limit, beyond the leg's "
        "reach). The table is followed by a legend of its columns and units.",
    )
    parser.add_argument(
        "--json", metavar="FILE", type=writable_file, help="also write the table as JSON (atomically)"
    )
    parser.add_argument("--seed", type=seed, default=0, help="seed of the target set, >= 0 (default 0)")
    parser.add_argument(
        "--targets",
        type=int_in(1, 100_000),
        default=200,
        help="number of targets per robot, 1..100000 (default 200)",
    )
    parser.set_defaults(run=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the benchmark, print the table, write the JSON if asked."""
    from crane_dynamics.io import write_json
    from crane_ik.benchmark import format_legend, format_table, run_benchmark

    report = run_benchmark(seed=args.seed, n_targets=args.targets)
    print(format_table(report))
    print(format_legend())
    if args.json:
        write_json(args.json, report)
        print(f"wrote {args.json}")
    return 0
