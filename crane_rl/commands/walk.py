"""``crane walk``: simulate CRANE walking on a terrain with the paper's control chain and write the results.

Writes into ``--out``: ``metrics.json`` (success, steps, speed, joint tracking errors per joint in degrees and
radians, SAME, foothold errors, misplaced fraction, peak torques, joint-limit violations, ...),
``trajectory.npz``, ``footholds.png``, ``joint_errors.png`` and ``replay.html`` (a self-contained meshcat
replay). A rerun into the same ``--out`` replaces these files and removes those of them it does not
write (e.g. ``replay.html`` with ``--no-replay``); other files in the folder are left alone. One run at a
time per folder: a second run into a folder in use exits 2 naming the other run's pid. Exit code 0 when
the robot walked all ``--steps``, 1 when it fell, 2 on bad input or a failed write.

Under ``--contact-model frictional`` (the default) each foot sticks, slides or leaves the ground as the
forces ask (double support, slipping and lift-off are modes, reported as ``contact_mode`` events and in
the metrics: double-support and airborne time, slip distance per foot); a run ends only by a fall, and a
joint over its velocity limit is counted (the output says the walk is not physical). Under
``--contact-model pinned`` (the paper's model) the ground force on the stance foot is computed at both ends
of every control period: with ``--physics-checks stop`` the first sample where the foot would pull on the
ground, slip or a joint overspeeds ends the run as a fall (``lift_off``, ``slip``, ``joint_speed``); with
``record`` the walk runs to its end and the output says it is not physical (use it with ``--preset
legacy``).

With ``--engine mujoco`` the same walker runs in MuJoCo instead (3 mm sphere feet, the terrain as boxes,
capsules on the links that make a knee or the body on the ground a fall; 1 kHz control over 0.5 ms
MuJoCo steps; settings by ``--set mujoco.KEY=VALUE``): the same files from the same metric code, the
engine named in ``metrics.json``, and MuJoCo's contact force on each foot in ``trajectory.npz``'s
``foot_force`` [N, 2, 2]. Without the ``mujoco`` package it exits 2 naming the extra that installs it.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

# Only light modules at the top: `crane --help` builds this parser without numpy, Pinocchio or torch.
from crane_dynamics.choices import BACKENDS, CONTACT_MODELS, INTEGRATORS, PHYSICS_CHECKS, TERRAIN_NAMES
from crane_rl.cli import RawDescriptionHelpFormatter, check_out_folder, help_text
from crane_rl.commands.arguments import add_set_option, float_in, int_in, seed, walk_overrides
from crane_rl.commands.out_folder import own_folder
from crane_rl.walking.choices import CONTROLLERS, ENGINES, GAITS, WALK_LIMITS, WALKER_PRESET_NAMES

if TYPE_CHECKING:
    from crane_rl.walking.walks import WalkSpec


def _limits(name: str) -> str:
    lo, hi = WALK_LIMITS[name]
    return f"{lo:g}..{hi:g}"


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "walk",
        help="walk CRANE on a terrain",
        description=help_text(__doc__),
        formatter_class=RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--terrain",
        choices=list(TERRAIN_NAMES),
        default="flat",
        help="the ground to walk on (layouts: docs/walker.md, Terrains; default flat)",
    )
    parser.add_argument(
        "--height",
        type=float_in(*WALK_LIMITS["height_m"], lo_open=True),
        default=None,
        help="stair riser height [m] (stairs, default 0.02) or stone height amplitude [m] "
        f"(random-stones, default 0.02); in ({_limits('height_m')}]",
    )
    parser.add_argument(
        "--step-length",
        type=float_in(*WALK_LIMITS["step_length_m"]),
        default=None,
        help="stone spacing (stones, default 0.3) / stair tread (stairs, default 0.3) / free "
        f"step (flat, default 0.34) [m]; in [{_limits('step_length_m')}]",
    )
    parser.add_argument(
        "--steps",
        type=int_in(*WALK_LIMITS["steps"]),
        default=20,
        help=f"touchdowns to simulate, {_limits('steps')} (default 20)",
    )
    parser.add_argument(
        "--controller",
        choices=list(CONTROLLERS),
        default="hf",
        help="joint controller: hf, the paper's human-simulated fuzzy control; pd, fixed gains; hfcddpg / "
        "hfcddpg-cl, HF with a learned swing-leg correction (default hf)",
    )
    parser.add_argument(
        "--policy",
        default=None,
        help="hfcddpg: a corrector policy.pt or a folder with state1..4/policy.pt; hfcddpg-cl: a residual "
        "policy.pt from `crane train-residual` (default: the shipped ones)",
    )
    parser.add_argument(
        "--gait",
        choices=list(GAITS),
        default="foothold",
        help="foothold: the paper's chain (default); timed: the time-based baseline",
    )
    parser.add_argument(
        "--seed", type=seed, default=0, help="seeds random stones and the initial noise, >= 0 (default 0)"
    )
    parser.add_argument(
        "--init-noise",
        type=float_in(*WALK_LIMITS["init_noise_rad"]),
        default=0.0,
        help="std of a seeded perturbation of the start pose (torso lean, stance knee) [rad], in "
        f"[{_limits('init_noise_rad')}] (default 0)",
    )
    parser.add_argument(
        "--dt",
        type=float_in(*WALK_LIMITS["control_dt_s"]),
        default=1e-3,
        help=f"control period [s], in [{_limits('control_dt_s')}] (default 0.001)",
    )
    parser.add_argument("--integrator", choices=list(INTEGRATORS), default="rk4", help="(default rk4)")
    parser.add_argument(
        "--backend",
        choices=list(BACKENDS),
        default="fast",
        help="fast: the quiet control periods compiled by numba from the same Python (the same results "
        "to 1e-9); reference: every period in Python (default fast)",
    )
    parser.add_argument(
        "--preset",
        choices=list(WALKER_PRESET_NAMES),
        default="default",
        help="walker configuration: default (the stance foot only pushes) or legacy (the walker of the "
        "tables measured before the ground force was checked; its foot pulls, see docs/walker.md, "
        "Presets) "
        "(default: default)",
    )
    parser.add_argument(
        "--physics-checks",
        choices=list(PHYSICS_CHECKS),
        default="stop",
        help="stop: end the run when the stance foot would pull or slip or a joint overspeeds; record: "
        "count those samples and keep walking (default: stop)",
    )
    parser.add_argument(
        "--contact-model",
        choices=list(CONTACT_MODELS),
        default="frictional",
        help="frictional: each foot sticks, slides or lifts as the forces ask, a run ends only by a fall; "
        "pinned: the paper's model, a pinned stance foot and instantaneous double support, where "
        "--physics-checks decides what a force outside the cone does (default: frictional)",
    )
    add_set_option(
        parser, "crane_rl.walking.walker_config.WalkerConfig, on top of --preset", "control.stance_kp=320,150"
    )
    parser.add_argument(
        "--engine",
        choices=list(ENGINES),
        default="crane",
        help="crane: crane's own hybrid simulator; mujoco: the same walker driven in MuJoCo (needs the "
        "mujoco package; its settings by --set mujoco.KEY=VALUE, e.g. mujoco.timestep_s=0.00025, see "
        "crane_dynamics.fast.mujoco_model.MujocoConfig) (default crane)",
    )
    parser.add_argument("--no-replay", action="store_true", help="skip replay.html")
    parser.add_argument(
        "--out", default=None, help="output folder (its parent must exist; default: write nothing)"
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from crane_rl.walking.walker_config import WALKER_PRESETS
    from crane_rl.walking.walks import WalkSpec

    pairs, mujoco = split_mujoco_settings(args.set)
    if args.engine == "mujoco":
        from crane_rl.walking.mujoco_engine import require_mujoco

        require_mujoco()  # one line naming the extra, before any work
    elif mujoco:
        raise ValueError("--set mujoco.*: MuJoCo settings apply to --engine mujoco only")
    walker, sim = walk_overrides(WALKER_PRESETS[args.preset](), pairs)
    spec = WalkSpec(
        terrain=args.terrain,
        steps=args.steps,
        controller=args.controller,
        policy=args.policy,
        seed=args.seed,
        height_m=args.height,
        step_length_m=args.step_length,
        init_noise_rad=args.init_noise,
        control_dt_s=args.dt,
        integrator=args.integrator,
        gait=args.gait,
        physics_checks=args.physics_checks,
        contact_model=args.contact_model,
        backend=args.backend,
        preset=args.preset,
        walker=walker,
        sim=sim,
        engine=args.engine,
        mujoco=mujoco,
    )
    spec.validate()
    if args.out is None:
        return _walk(spec, args, None)
    with own_folder(check_out_folder(args.out), "walk") as out:
        return _walk(spec, args, out)


#: ``--set`` keys with this prefix set :class:`crane_dynamics.fast.mujoco_model.MujocoConfig` fields.
MUJOCO_PREFIX = "mujoco."


def split_mujoco_settings(pairs: list[tuple[str, str]] | None) -> tuple[list[tuple[str, str]], dict]:
    """``--set`` pairs without the ``mujoco.KEY=VALUE`` ones, and those as ``MujocoConfig`` fields
    (``WalkSpec.mujoco``), checked against the config's types and ranges.

    Raises:
        ValueError: an unknown MuJoCo setting or a bad value (the message names it and what is valid).
    """
    pairs = pairs or []
    own = [(k[len(MUJOCO_PREFIX) :], v) for k, v in pairs if k.startswith(MUJOCO_PREFIX)]
    rest = [(k, v) for k, v in pairs if not k.startswith(MUJOCO_PREFIX)]
    if not own:
        return rest, {}
    from crane_dynamics.fast.mujoco_model import MujocoConfig
    from crane_rl.commands.arguments import apply_overrides

    try:
        config = apply_overrides(MujocoConfig(), own)
    except ValueError as err:
        raise ValueError(str(err).replace("--set ", f"--set {MUJOCO_PREFIX}", 1)) from None
    return rest, {key: getattr(config, key) for key, _ in own}


def _outcome(m: dict) -> str:
    """``success``, or ``FAILED (why)``: the run's termination; only a walk that ran out of steps before
    its terrain is told to take more."""
    from crane_rl.walking.walks import failure_reason

    if m["success"]:
        return "success"
    if m["termination"] == "steps_done" and not m["reached_terrain"]:
        return f"FAILED ({failure_reason(m)}; use more --steps)"
    before = "" if m["reached_terrain"] else ", before reaching the terrain"
    return f"FAILED ({failure_reason(m)}{before})"


def _walk(spec: WalkSpec, args: argparse.Namespace, out) -> int:
    from crane_rl.walking.walks import simulate_walk, write_walk

    walk = simulate_walk(spec, progress=sys.stderr.isatty())
    m = walk.metrics
    outcome = _outcome(m)
    line = (
        f"{spec.terrain} / {spec.controller}{' (MuJoCo)' if spec.engine == 'mujoco' else ''}: {outcome}"
        f" - {m['steps']} steps, {m['distance_m']:.2f} m in {m['sim_time_s']:.2f} s"
        f" ({m['mean_speed_mps']:.2f} m/s), step {m['step_length_m']['last10_mean'] or 0:.3f} m,"
        f" period {m['period_s']['last10_mean'] or 0:.3f} s, limit violation"
        f" {m['max_joint_limit_violation_rad']:.3g} rad, {m['realtime_factor'] or 0:.1f}x real time"
    )
    if m.get("same_deg") is not None:
        mean_err = m.get("foothold_mean_abs_error_m")
        frac = m.get("misplaced_fraction")
        line += f"; SAME {m['same_deg']:.3f} deg ({m['same_rad']:.4f} rad)" + (
            f", foothold |error| {mean_err * 100:.1f} cm, misplaced {frac:.0%}"
            if mean_err is not None
            else ""
        )
    print(line)
    if not m["physical"]:
        n = m["force_samples"]
        print(
            f"warning: not a physical walk: the stance foot pulled on the ground in {m['lift_off_samples']} "
            f"of {n} samples (min f_z {m['min_normal_force_n']:.0f} N), slipped in {m['slip_samples']}, "
            f"a joint was past its position limit in {m.get('joint_limit_samples', 0)} "
            f"(by up to {m['max_joint_limit_violation_rad']:.3f} rad) and over its velocity limit in "
            f"{m['joint_speed_samples']} "
            f"(max {m['max_joint_speed_rad_s']:.1f} rad/s); torque reversals in "
            f"{m['torque_reversal_share']:.1%} of the control periods"
        )
    if out is not None:
        paths = write_walk(out, walk.result, m, walk, replay=not args.no_replay)
        print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0 if m["success"] else 1
