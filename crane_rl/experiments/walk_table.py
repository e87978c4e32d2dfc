"""Every terrain of the paper × controller in one table (markdown on stdout).

Usage::

    python -m crane_rl.experiments.walk_table --steps 20 [--controllers pd,hf] [--seeds 0,1,2] [--jobs 2]
        [--preset default|legacy] [--physics-checks stop|record] [--contact-model frictional|pinned]

Each row is one seeded ``crane walk`` run (:func:`crane_rl.walking.walks.simulate_walk`, the CLI's
terrain layouts):
steps walked, fell? (the termination reason), mean |foothold error| [cm], misplaced fraction, SAME [deg],
the ground-force figures (physical?, samples pulling, min f_z [N], max |f_x|/f_z, max joint speed) and
the contact modes' (double-support time [s], slip distance of both feet [mm]). With ``engine="mujoco"``
the same columns come from the walk in MuJoCo; with ``engine="both"`` crane's columns are followed by
:data:`BOTH_HEADER`: whether the cell walks in MuJoCo (or why not), the mean speed [m/s] and mean step
length [m] in crane and in MuJoCo, and MuJoCo's mean |foothold error| [cm].
"""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor

from crane_rl.report.paper import STAIR_HEIGHTS_M, STONE_SPACINGS_M
from crane_rl.walking.walker_config import WalkerConfig
from crane_rl.walking.walks import WalkSpec, failure_reason, simulate_walk

#: (terrain, height [m], step length [m]) of the issue's terrain list.
TERRAIN_LIST = [
    ("flat", None, None),
    *(("stairs", h, None) for h in STAIR_HEIGHTS_M),
    *(("stones", None, s) for s in STONE_SPACINGS_M),
    ("random-stones", None, None),
]
HEADER = [
    "terrain",
    "controller",
    "steps",
    "fell?",
    "mean abs foothold error [cm]",
    "misplaced (> 2 cm)",
    "SAME [deg]",
    "physical?",
    "f_z < 0 samples",
    "min f_z [N]",
    "max abs(f_x)/f_z",
    "max joint speed [rad/s]",
    "double support [s]",
    "slip [mm]",
]
#: Columns added by ``engine="both"``.
BOTH_HEADER = [
    "walks in MuJoCo",
    "speed crane [m/s]",
    "speed MuJoCo [m/s]",
    "step crane [m]",
    "step MuJoCo [m]",
    "foothold error MuJoCo [cm]",
]


def _fmt(value: float | None, spec: str, scale: float = 1.0) -> str:
    return "-" if value is None else format(value * scale, spec)


def _walked(m: dict) -> str:
    """``no``, or ``yes (why)``: whether a run fell (a run that ended before its terrain did not fall,
    but did not walk the cell either); why in words with the code, its ``|`` escaped for the table."""
    if m["success"]:
        return "no"
    why = failure_reason(m).replace("|", "\\|")  # a slip's detail quotes |f_x|
    return ("no" if m["termination"] == "steps_done" else "yes") + f" ({why})"


def _row(args: tuple) -> str:
    (name, height, length), controller, seed, steps, preset, checks, walker, sim, contact_model = args[:9]
    engine, mujoco, init_noise_rad = args[9:] if len(args) > 9 else ("crane", {}, 0.0)
    spec = WalkSpec(
        terrain=name,
        steps=steps,
        controller=controller,
        seed=seed,
        init_noise_rad=init_noise_rad,
        height_m=height,
        step_length_m=length,
        preset=preset,
        physics_checks=checks,
        contact_model=contact_model,
        walker=walker,
        sim=sim,
        engine="mujoco" if engine == "mujoco" else "crane",
        mujoco=mujoco if engine == "mujoco" else {},
    )
    m = simulate_walk(spec).metrics
    label = name + (f" {height} m" if height else "") + (f" {length} m" if length else "")
    label += f" (seed {seed})" if name == "random-stones" or init_noise_rad > 0 else ""
    fell = _walked(m)
    cells = [
        label,
        controller,
        f"{m['steps']}/{steps}",
        fell,
        _fmt(m.get("foothold_mean_abs_error_m"), ".1f", 100.0),
        _fmt(m.get("misplaced_fraction"), ".0%"),
        _fmt(m.get("same_deg"), ".2f"),
        "yes" if m["physical"] else "no",
        str(m["lift_off_samples"]),
        _fmt(m["min_normal_force_n"], ".0f"),
        _fmt(m["max_friction_ratio"], ".2f"),
        _fmt(m["max_joint_speed_rad_s"], ".1f"),
        _fmt(m["double_support_time_s"], ".3f"),
        _fmt(sum(m["slip_distance_m"]), ".1f", 1000.0),
    ]
    if engine == "both":
        spec.engine, spec.mujoco = "mujoco", mujoco
        mj = simulate_walk(spec).metrics
        why = failure_reason(mj).replace("|", "\\|")  # a slip's detail quotes |f_x|
        walks = "yes" if mj["success"] else f"no ({mj['steps']}/{steps}: {why})"
        cells += [
            walks,
            _fmt(m["mean_speed_mps"], ".3f"),
            _fmt(mj["mean_speed_mps"], ".3f"),
            _fmt(m["step_length_m"]["mean"], ".3f"),
            _fmt(mj["step_length_m"]["mean"], ".3f"),
            _fmt(mj.get("foothold_mean_abs_error_m"), ".1f", 100.0),
        ]
    return "| " + " | ".join(cells) + " |"


def print_table(
    steps: int,
    controllers: list[str],
    seeds: list[int],
    jobs: int,
    preset: str,
    physics_checks: str,
    walker: WalkerConfig | None = None,
    sim: dict | None = None,
    contact_model: str = "frictional",
    engine: str = "crane",
    mujoco: dict | None = None,
    init_noise_rad: float = 0.0,
) -> int:
    """Print the walk table (markdown) to stdout, one row per run as it finishes in order; ``walker``
    replaces the preset's configuration and ``sim`` sets simulator fields (``crane walk-table --set``);
    ``engine`` is ``"crane"``, ``"mujoco"`` or ``"both"`` (module docstring), ``mujoco`` the MuJoCo
    engine's settings (``WalkSpec.mujoco``), ``init_noise_rad`` each run's seeded start perturbation
    (``WalkSpec.init_noise_rad``)."""
    runs = []
    for terrain in TERRAIN_LIST:
        for controller in controllers:
            # A seed draws a random-stones layout; with a start perturbation it seeds every cell's too.
            for seed in seeds if terrain[0] == "random-stones" or init_noise_rad > 0 else [0]:
                runs.append(
                    (
                        terrain,
                        controller,
                        seed,
                        steps,
                        preset,
                        physics_checks,
                        walker,
                        sim or {},
                        contact_model,
                        engine,
                        mujoco or {},
                        init_noise_rad,
                    )
                )
    header = HEADER + (BOTH_HEADER if engine == "both" else [])
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for row in pool.map(_row, runs):
            print(row, flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m crane_rl.experiments.walk_table ARGS`` is ``crane walk-table ARGS``."""
    from crane_rl.cli import main as cli_main

    return cli_main(["walk-table", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
