"""``crane walk``: simulate CRANE walking on a terrain and write metrics and the trajectory."""

from __future__ import annotations

import argparse
import sys

from crane_dynamics.terrain import TERRAINS
from crane_rl.walking import CONTROLLERS, WalkSpec, run_walk, write_walk


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("walk", help="walk CRANE on a terrain", description=__doc__)
    parser.add_argument("--terrain", choices=list(TERRAINS), default="flat")
    parser.add_argument("--height", type=_positive_float, default=None, help="stair height [m]")
    parser.add_argument("--step-length", type=_positive_float, default=None, help="stone spacing / stair tread [m]")
    parser.add_argument("--steps", type=_positive_int, default=20, help="touchdowns to simulate")
    parser.add_argument("--controller", choices=list(CONTROLLERS), default="pd")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--init-noise", type=float, default=0.0, help="initial joint-angle noise std [rad]")
    parser.add_argument("--dt", type=_positive_float, default=1e-3, help="control period [s]")
    parser.add_argument("--integrator", choices=["rk4", "semi-implicit-euler"], default="rk4")
    parser.add_argument("--out", default=None, help="output folder (its parent must exist)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    spec = WalkSpec(
        terrain=args.terrain, steps=args.steps, controller=args.controller, seed=args.seed,
        height_m=args.height, step_length_m=args.step_length, init_noise_rad=args.init_noise,
        control_dt_s=args.dt, integrator=args.integrator,
    )
    spec.validate()
    if args.out is not None:
        from pathlib import Path

        parent = Path(args.out).resolve().parent
        if not parent.is_dir():
            raise FileNotFoundError(f"--out {args.out}: parent folder {parent} does not exist")
    result, metrics = run_walk(spec, progress=sys.stderr.isatty())
    m = metrics
    print(
        f"{spec.terrain} / {spec.controller}: {'success' if m['success'] else 'FAILED (' + m['termination'] + ')'}"
        f" - {m['steps']} steps, {m['distance_m']:.2f} m in {m['sim_time_s']:.2f} s"
        f" ({m['mean_speed_mps']:.2f} m/s), step {m['step_length_m']['last10_mean'] or 0:.3f} m,"
        f" period {m['period_s']['last10_mean'] or 0:.3f} s, limit violation"
        f" {m['max_joint_limit_violation_rad']:.3g} rad, {m['realtime_factor'] or 0:.1f}x real time"
    )
    if args.out is not None:
        paths = write_walk(args.out, result, metrics)
        print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0 if m["success"] else 1
