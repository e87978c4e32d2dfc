"""``crane sim-bench``: the 1 kHz closed loop per control period on each backend, MuJoCo as the outside
anchor, the compiled walkers batched, and the reference loop's cost split.

Rows: the PD timed gait on flat ground (``pd-timed``) on the reference and fast backends and, when the
``mujoco`` package is installed (the bench extra), MuJoCo's RK4 on the same pinned chain with a numpy PD;
the paper's foothold walker with HF and the QP IK (``hf-foothold``, flat ground) on both backends, and
over the 0.03 m stairs (``hf-stairs-0.03``, 20 steps, the frictional contact model's double-support and
time-stepper periods included).
Batch: n compiled PD walkers stepped one control period per call. Residual env: HFCDDPG-CL's TorchRL
environment (``crane train-residual``'s), per walker-decision, for n walkers on the fast backend and 8 on
the reference backend. Every row is timed after a short warm-up walk in the same process (compiling or
loading the compiled code is not a step's cost); the fast walker rows are the median of three walks.
Times are wall-clock on this machine: compare ratios within one run.
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

# Only light modules at the top: `crane --help` builds this parser without numpy, Pinocchio or torch.
from crane_rl.cli import help_text
from crane_rl.commands.arguments import float_in, writable_file

if TYPE_CHECKING:
    from crane_dynamics.benchmark import WalkerTiming

BATCH_SIZES = (1, 8, 64, 256)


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


def measure_foothold_walk(backend: str, sim_time_s: float) -> WalkerTiming:
    """The foothold walker with HF on flat ground, about ``sim_time_s`` [s] of walking."""
    from crane_dynamics.benchmark import WalkerTiming
    from crane_rl.walking.walks import WalkSpec, simulate_walk

    # A warm-up walk first: compiling or loading the compiled code.
    simulate_walk(WalkSpec(terrain="flat", controller="hf", steps=2, backend=backend))
    steps = max(1, math.ceil(sim_time_s / 0.5))
    spec = WalkSpec(terrain="flat", controller="hf", steps=steps, backend=backend)
    result = _median_walk(spec, 3 if backend == "fast" else 1)
    return WalkerTiming("hf-foothold", backend, float(result.t[-1]), result.wall_time_s, len(result.t) - 1)


def _median_walk(spec, repeats: int):
    """The walk of ``spec`` whose rollout took the median wall time of ``repeats`` runs (a fast walk takes
    tens of milliseconds: one run is at the mercy of the machine's other work)."""
    from crane_rl.walking.walks import simulate_walk

    results = sorted((simulate_walk(spec).result for _ in range(repeats)), key=lambda r: r.wall_time_s)
    return results[len(results) // 2]


def measure_stairs_walk(backend: str, sim_time_s: float) -> WalkerTiming:
    """The foothold walker with HF over the 0.03 m stairs on the default frictional contact model (its
    step down runs double-support and time-stepper periods): 20 steps at the default ``sim_time_s`` of
    5 s (as far as it walks), proportionally fewer for a shorter one."""
    from crane_dynamics.benchmark import WalkerTiming
    from crane_rl.walking.walks import WalkSpec, simulate_walk

    simulate_walk(WalkSpec(terrain="stairs", height_m=0.03, controller="hf", steps=2, backend=backend))
    steps = min(20, max(1, math.ceil(4.0 * sim_time_s)))
    spec = WalkSpec(terrain="stairs", height_m=0.03, controller="hf", steps=steps, backend=backend)
    result = _median_walk(spec, 3 if backend == "fast" else 1)
    return WalkerTiming("hf-stairs-0.03", backend, float(result.t[-1]), result.wall_time_s, len(result.t) - 1)


#: Walkers per residual-environment row: the fast backend's, and the reference backend's one.
ENV_SIZES = (1, 8, 64)
ENV_REFERENCE_SIZE = 8


def measure_residual_env(backend: str, n: int, sim_time_s: float) -> dict:
    """HFCDDPG-CL's closed-loop TorchRL environment (``crane train-residual``'s) with ``n`` walkers on
    ``backend``: wall-clock per walker-decision [us] over seeded random actions, after a few warm-up
    decisions (the first walks' construction and compile or cache load excluded); walks that end are reset
    inside the timing, as in training."""
    import time

    import numpy as np
    import torch

    from crane_rl.closed_loop.residual_env import ResidualWalkEnv, default_config

    env = ResidualWalkEnv(default_config(backend=backend), num_walkers=n, seed=0)
    td = env.reset()
    rng = np.random.default_rng(0)
    dq = env.dq_max.numpy()

    def step(td):
        td["action"] = torch.as_tensor(rng.uniform(-dq, dq, (n, 2)), dtype=torch.float32)
        return env.step_and_maybe_reset(td)[1]

    for _ in range(3):
        td = step(td)
    decisions = max(4, math.ceil(8 * sim_time_s * (64 / n) ** 0.5))
    start = time.perf_counter()
    for _ in range(decisions):
        td = step(td)
    wall = time.perf_counter() - start
    return {
        "env": "residual",
        "backend": backend,
        "n": n,
        "us_per_walker_decision": wall / (decisions * n) * 1e6,
    }


def run(args: argparse.Namespace) -> int:
    from crane_dynamics.benchmark import (
        format_rows,
        format_timing,
        measure_batch,
        measure_closed_loop,
        measure_mujoco_pd,
        measure_timed_walk,
    )
    from crane_dynamics.io import write_json

    rows = [measure_timed_walk(backend, args.sim_time) for backend in ("reference", "fast")]
    mujoco_row = measure_mujoco_pd(args.sim_time)
    if mujoco_row is not None:
        rows.append(mujoco_row)
    rows += [measure_foothold_walk(backend, args.sim_time) for backend in ("reference", "fast")]
    rows += [measure_stairs_walk(backend, args.sim_time) for backend in ("reference", "fast")]
    batch = [measure_batch(n) for n in BATCH_SIZES]
    split = [measure_closed_loop(args.sim_time, integ) for integ in ("rk4", "semi-implicit-euler")]
    env = [measure_residual_env("fast", n, args.sim_time) for n in ENV_SIZES]
    env.append(measure_residual_env("reference", ENV_REFERENCE_SIZE, args.sim_time))
    print(format_rows(rows, batch))
    print(f"\n{'residual env':<14}{'backend':<11}{'us/walker-decision':>20}")
    for e in env:
        print(f"{'n=' + str(e['n']):<14}{e['backend']:<11}{e['us_per_walker_decision']:>20.0f}")
    ref, fast = rows[0], rows[1]
    hf_ref, hf_fast = rows[-4], rows[-3]
    stairs_ref, stairs_fast = rows[-2], rows[-1]
    print(f"\npd-timed: fast {ref.us_per_step / fast.us_per_step:.1f}x the reference backend", end="")
    if mujoco_row is not None:
        print(f", {mujoco_row.us_per_step / fast.us_per_step:.1f}x MuJoCo", end="")
    print(
        f"; hf-foothold: fast {hf_ref.us_per_step / hf_fast.us_per_step:.1f}x the reference backend", end=""
    )
    print(
        f"; hf-stairs-0.03: fast {stairs_ref.us_per_step / stairs_fast.us_per_step:.1f}x the reference "
        "backend",
        end="",
    )
    gain = batch[0]["us_per_walker_step"] / batch[2]["us_per_walker_step"]
    print(f"; batch n=64 {gain:.1f}x cheaper per walker-step than n=1", end="")
    env_fast = {e["n"]: e["us_per_walker_decision"] for e in env if e["backend"] == "fast"}
    env_ref = env[-1]["us_per_walker_decision"]
    print(
        f"; residual env: fast n=64 {env_ref / env_fast[64]:.1f}x the reference env at "
        f"n={ENV_REFERENCE_SIZE}, {env_fast[1] / env_fast[64]:.1f}x cheaper per walker-decision than n=1"
    )
    if mujoco_row is None:
        print("(no MuJoCo row: pip install mujoco, or the bench extra)")
    print("\nreference loop, per control period:")
    print(format_timing(split))
    if args.json:
        write_json(
            args.json,
            {
                "rows": [r.as_dict() for r in rows],
                "batch": batch,
                "env": env,
                "reference_split": [r.as_dict() for r in split],
            },
        )
    return 0
