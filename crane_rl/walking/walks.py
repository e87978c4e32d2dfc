"""Closed-loop walking runs: terrain + walking controller + simulator, and the files they write.

This is where planner, IK and joint controller meet (``crane_dynamics`` knows nothing of IK or RL).

The walking controller is the paper's chain (:class:`crane_rl.walking.walker.FootholdGait`: foothold → swing
trajectory → IK → joint reference → PD or HF), started from standing by timed start-up steps. The old
time-based baseline (:class:`crane_dynamics.gait.TimedGait`) stays available as ``gait="timed"``.

Terrain layouts of a run (:func:`build_terrain`; chosen so the start-up and the step-length ramp happen on
level ground before the terrain feature, and documented in ``docs/walker.md``, "Terrains"):

* ``flat``: z = 0 everywhere; free footholds every ``--step-length`` (default the walker's
  ``footholds.flat_step_length_m``, 0.34 m).
* ``stairs``: 3 steps up, a 2-tread landing, 3 steps down, riser ``--height`` (default 0.02 m), tread
  ``--step-length`` (default 0.3 m: one footstep per tread), first riser at :data:`STAIRS_START_X_M`.
* ``stones``: :data:`STONE_COUNT` stones of width :data:`STONE_WIDTH_M` spaced ``--step-length`` (default
  0.3 m), the first at :data:`STONES_FIRST_X_M` (a start platform ends 5 cm before it).
* ``random-stones``: the same count and width, seeded spacings in [0.2, 0.32] m and heights in
  ±``--height`` (default 0.02 m), the first at :data:`STONES_FIRST_X_M`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from crane_dynamics.exceptions import StateError
from crane_dynamics.gait import TIMED_START_POSE, TimedGait, standing_start
from crane_dynamics.io import write_json, write_npz
from crane_dynamics.metrics import trajectory_arrays, walk_metrics
from crane_dynamics.model import CraneModel, default_crane
from crane_dynamics.rollout import Rollout
from crane_dynamics.simulator import (
    BACKENDS,
    CONTACT_MODELS,
    PHYSICS_CHECKS,
    HybridSimulator,
    SimConfig,
    SimResult,
)
from crane_dynamics.terrain import TERRAINS, Terrain, make_terrain
from crane_rl.walking.choices import CONTROLLERS, CORRECTED_CONTROLLERS, ENGINES, GAITS, WALK_LIMITS
from crane_rl.walking.walk_metrics import foothold_walk_metrics
from crane_rl.walking.walker import FootholdGait
from crane_rl.walking.walker_config import WALKER_PRESETS, WalkerConfig, make_joint_controller

#: x of the first stair riser [m]: the start-up (≈ 0.6 m) and two ramp steps come first.
STAIRS_START_X_M = 1.0
#: Centre of the first stone [m] (uniform and random stones): the start-up (≈ 0.6 m) and a ramp of about
#: three steps from the start-up step length to the stone spacing come first.
STONES_FIRST_X_M = 1.5
#: Stone width [m]: 10 cm (±5 cm around each centre), more than the largest foothold error of the
#: uncorrected controllers (≈ 3.6 cm measured), so a misplaced foot (> 2 cm) is counted, not fatal.
STONE_WIDTH_M = 0.10
#: Number of stones.
STONE_COUNT = 14
#: Default stone height amplitude of ``random-stones`` [m] (heights uniform in ±this).
RANDOM_STONE_HEIGHT_M = 0.02


#: SimConfig fields a WalkSpec sets through its own attributes.
SPEC_SIM_FIELDS = ("control_dt_s", "integrator", "physics_checks", "contact_model", "backend")
#: Their command-line options.
SPEC_SIM_OPTIONS = {
    "control_dt_s": "--dt",
    "integrator": "--integrator",
    "physics_checks": "--physics-checks",
    "contact_model": "--contact-model",
    "backend": "--backend",
}


@dataclass
class WalkSpec:
    """One walking run.

    Attributes:
        terrain: terrain name (``flat``, ``stairs``, ``stones``, ``random-stones``).
        steps: touchdowns to simulate (start-up steps included).
        controller: ``pd``, ``hf``, ``hfcddpg`` (HF + the paper's offline CDDPG corrector) or
            ``hfcddpg-cl`` (HF + the residual trained in the closed-loop walk,
            :mod:`crane_rl.walking.residual`).
        seed: seeds the random terrain and the initial-state perturbation.
        height_m: stair riser height [m] (stairs) or stone height amplitude [m] (random stones).
        step_length_m: stone spacing / stair tread [m] (stones, stairs).
        init_noise_rad: std of a seeded perturbation of the standing start's torso lean and stance-knee
            flexion [rad]; the start pose is re-solved, so both feet stay on the ground.
        control_dt_s: control period [s].
        integrator: ``rk4`` or ``semi-implicit-euler``.
        gait: ``foothold`` (the paper's chain) or ``timed`` (the time-based baseline).
        walker: walker configuration (None: the ``preset``'s; its joint controller is set from
            ``controller``).
        policy: the learned correction: for ``hfcddpg`` a ``policy.pt`` or a folder of four (see
            :mod:`crane_rl.walking.hfcddpg`), for ``hfcddpg-cl`` a residual ``policy.pt``; None: the
            shipped one.
        physics_checks: ``"stop"`` (default) ends the run at the first sample where the stance foot
            pulls, slips or a joint overspeeds, as a fall (``termination`` ``lift_off`` / ``slip`` /
            ``joint_speed``); ``"record"`` keeps going and counts those samples (``metrics.json``:
            ``physical``).
        contact_model: ``"frictional"`` (default: contact modes per foot, a run ends only by a fall) or
            ``"pinned"`` (the paper's pinned stance foot; ``physics_checks`` applies to it), see
            :class:`SimConfig`.
        preset: the walker configuration when ``walker`` is None: ``"default"``
            (:func:`crane_rl.walking.walker_config.default_walker_config`, a stance foot that only pushes)
            or ``"legacy"`` (:func:`crane_rl.walking.walker_config.legacy_walker_config`, the walker of
            the tables measured before the ground force was checked; its stance foot pulls, so run it
            with ``physics_checks="record"``).
        backend: the simulator backend, ``"fast"`` or ``"reference"`` (:class:`SimConfig`).
        sim: any other :class:`SimConfig` fields, by name (e.g. ``{"friction_mu": 0.6}``; the ones above
            have their own attributes; ``max_time_s`` defaults to ``2 s × steps + 5 s``).
        engine: ``"crane"`` (default: crane's hybrid simulator) or ``"mujoco"`` (the same walker driven
            in MuJoCo, :mod:`crane_rl.walking.mujoco_engine`; needs the ``mujoco`` package).
        mujoco: :class:`~crane_dynamics.fast.mujoco_model.MujocoConfig` fields, by name (e.g.
            ``{"timestep_s": 2.5e-4}``); engine ``"mujoco"`` only.
    """

    terrain: str = "flat"
    steps: int = 20
    controller: str = "pd"
    seed: int = 0
    height_m: float | None = None
    step_length_m: float | None = None
    init_noise_rad: float = 0.0
    control_dt_s: float = 1e-3
    integrator: str = "rk4"
    gait: str = "foothold"
    walker: WalkerConfig | None = field(default=None, repr=False)
    policy: str | None = None
    physics_checks: str = "stop"
    contact_model: str = "frictional"
    preset: str = "default"
    backend: str = "fast"
    sim: dict = field(default_factory=dict)
    engine: str = "crane"
    mujoco: dict = field(default_factory=dict)

    def validate(self) -> None:
        if self.engine not in ENGINES:
            raise ValueError(f"unknown engine {self.engine!r}; valid engines: {', '.join(ENGINES)}")
        if self.mujoco and self.engine != "mujoco":
            raise ValueError("mujoco settings apply to engine mujoco only")
        mujoco = self.mujoco_config()  # MujocoConfig validates the names and values
        if self.engine == "mujoco":
            from crane_dynamics.fast.mujoco_model import substeps

            substeps(self.control_dt_s, mujoco.timestep_s)
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown backend {self.backend!r}; valid backends: {', '.join(BACKENDS)}")
        if self.terrain not in TERRAINS:
            raise ValueError(f"unknown terrain {self.terrain!r}; valid terrains: {', '.join(TERRAINS)}")
        if self.controller not in CONTROLLERS:
            raise ValueError(
                f"unknown controller {self.controller!r}; valid controllers: {', '.join(CONTROLLERS)}"
            )
        if self.preset not in WALKER_PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; valid presets: {', '.join(WALKER_PRESETS)}")
        if self.physics_checks not in PHYSICS_CHECKS:
            raise ValueError(
                f"unknown physics_checks {self.physics_checks!r}; valid: {', '.join(PHYSICS_CHECKS)}"
            )
        if self.contact_model not in CONTACT_MODELS:
            raise ValueError(
                f"unknown contact_model {self.contact_model!r}; valid: {', '.join(CONTACT_MODELS)}"
            )
        if self.gait not in GAITS:
            raise ValueError(f"unknown gait {self.gait!r}; valid gaits: {', '.join(GAITS)}")
        for name in ("steps", "seed"):
            value, (lo, hi) = getattr(self, name), WALK_LIMITS[name]
            if not isinstance(value, int | np.integer) or isinstance(value, bool) or not lo <= value <= hi:
                raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
        for name in ("height_m", "step_length_m", "init_noise_rad", "control_dt_s"):
            value, (lo, hi) = getattr(self, name), WALK_LIMITS[name]
            if value is None and name in ("height_m", "step_length_m"):
                continue
            positive = name == "height_m"  # (0, hi]: a zero riser is flat ground
            ok = isinstance(value, int | float) and math.isfinite(value) and value <= hi
            ok = ok and (value > lo if positive else value >= lo)
            if not ok:
                interval = f"{'(' if positive else '['}{lo:g}, {hi:g}]"
                raise ValueError(f"{name} must be a number in {interval}, got {value!r}")
        if self.controller in CORRECTED_CONTROLLERS and self.gait != "foothold":
            raise ValueError(
                f"controller {self.controller} corrects the foothold gait's references; use gait foothold"
            )
        if self.policy is not None and self.controller not in CORRECTED_CONTROLLERS:
            raise ValueError(
                f"a policy is used by controllers {', '.join(CORRECTED_CONTROLLERS)} only, "
                f"not {self.controller!r}"
            )
        if self.walker is not None and not isinstance(self.walker, WalkerConfig):
            raise ValueError(f"walker must be a WalkerConfig, got {type(self.walker).__name__}")
        own = set(SPEC_SIM_FIELDS)
        settable = sorted({f.name for f in fields(SimConfig)} - own)
        for key in self.sim:
            if key in own:
                option = SPEC_SIM_OPTIONS[key]
                raise ValueError(
                    f"sim.{key}: set it with the spec's own {key} (not through sim; crane walk {option})"
                )
            if key not in settable:
                raise ValueError(f"sim.{key}: no such simulator setting; valid: {', '.join(settable)}")
        self.sim_config()  # SimConfig validates the values

    def walker_config(self) -> WalkerConfig:
        """The walker configuration of the run: ``controller`` set to this spec's; on flat ground
        ``step_length_m`` sets the free step length."""
        # HFCDDPG = HF tracking the corrected references.
        joint_controller = "hf" if self.controller in CORRECTED_CONTROLLERS else self.controller
        changes: dict = {"control.controller": joint_controller}
        if self.terrain == "flat" and self.step_length_m is not None:
            changes["footholds.flat_step_length_m"] = self.step_length_m
        return (self.walker or WALKER_PRESETS[self.preset]()).with_overrides(changes)

    def sim_config(self) -> SimConfig:
        """The run's simulator configuration."""
        return SimConfig(
            control_dt_s=self.control_dt_s,
            integrator=self.integrator,
            physics_checks=self.physics_checks,
            contact_model=self.contact_model,
            backend=self.backend,
            **{"max_time_s": 2.0 * self.steps + 5.0, **self.sim},
        )

    def mujoco_config(self):
        """The run's :class:`~crane_dynamics.fast.mujoco_model.MujocoConfig` (engine ``"mujoco"``)."""
        from dataclasses import fields as dataclass_fields

        from crane_dynamics.fast.mujoco_model import MujocoConfig

        valid = [f.name for f in dataclass_fields(MujocoConfig)]
        for key in self.mujoco:
            if key not in valid:
                raise ValueError(f"mujoco.{key}: no such MuJoCo setting; valid: {', '.join(valid)}")
        return MujocoConfig(**self.mujoco)

    def as_dict(self) -> dict:
        """JSON-able description (the walker config expanded)."""
        out = {k: v for k, v in self.__dict__.items() if k != "walker"}
        out["walker"] = self.walker_config().as_dict() if self.gait == "foothold" else None
        return out


def build_terrain(spec: WalkSpec) -> Terrain:
    """The terrain of a run (layouts in the module docstring)."""
    params: dict = {}
    if spec.terrain == "stairs":
        params = dict(steps_up=3, landing_treads=2, steps_down=3, start_x_m=STAIRS_START_X_M)
        if spec.height_m is not None:
            params["height_m"] = spec.height_m
        if spec.step_length_m is not None:
            params["tread_m"] = spec.step_length_m
    elif spec.terrain == "stones":
        params = dict(count=STONE_COUNT, width_m=STONE_WIDTH_M, first_x_m=STONES_FIRST_X_M)
        if spec.step_length_m is not None:
            params["step_length_m"] = spec.step_length_m
    elif spec.terrain == "random-stones":
        amplitude = RANDOM_STONE_HEIGHT_M if spec.height_m is None else spec.height_m
        params = dict(
            seed=spec.seed,
            count=STONE_COUNT,
            width_m=STONE_WIDTH_M,
            first_x_m=STONES_FIRST_X_M,
            height_range_m=(-amplitude, amplitude),
        )
    return make_terrain(spec.terrain, **params)


def build_controller(spec: WalkSpec, crane: CraneModel, terrain: Terrain | None = None, correction=None):
    """The walking controller of a run.

    Args:
        spec: the run.
        crane: the robot.
        terrain: the run's terrain (None: built from ``spec``).
        correction: a ``reference_correction`` to use instead of the one ``spec.controller`` names
            (training a residual in the loop).
    """
    if spec.gait == "timed":
        cfg = spec.walker_config()
        return TimedGait(joint_controller=make_joint_controller(spec.controller, cfg.start.kp, cfg.start.kd))
    params = crane.params
    if correction is None and spec.controller == "hfcddpg":
        from crane_rl.walking.hfcddpg import SwingLegCorrection, load_quadrant_corrector

        correction = SwingLegCorrection(
            load_quadrant_corrector(spec.policy), params.lower_limits_rad, params.upper_limits_rad
        )
    elif correction is None and spec.controller == "hfcddpg-cl":
        from crane_rl.walking.residual import ResidualCorrection, load_residual_policy

        policy = load_residual_policy(spec.policy)
        correction = ResidualCorrection(
            policy, params.lower_limits_rad, params.upper_limits_rad, policy.config
        )
    return FootholdGait(
        terrain if terrain is not None else build_terrain(spec),
        spec.walker_config(),
        reference_correction=correction,
    )


@dataclass
class WalkRun:
    """A finished run: the rollout, its metrics, and what produced them."""

    spec: WalkSpec
    result: SimResult
    metrics: dict
    terrain: Terrain
    controller: object


@dataclass
class WalkInProgress:
    """A walk started by :func:`start_walk`: advance ``rollout`` (in pieces if you like), then
    :func:`finish_walk`."""

    spec: WalkSpec
    sim: HybridSimulator
    terrain: Terrain
    controller: object
    rollout: Rollout


def simulate_walk(
    spec: WalkSpec, crane: CraneModel | None = None, progress: bool = False, correction=None
) -> WalkRun:
    """Simulate one run and compute all its metrics (``correction``: see :func:`build_controller`), in
    ``spec.engine``."""
    if spec.engine == "mujoco":
        spec.validate()
        from crane_rl.walking.mujoco_engine import simulate_mujoco_walk

        return simulate_mujoco_walk(spec, crane, progress, correction)
    walk = start_walk(spec, crane, progress, correction)
    walk.rollout.advance()
    return finish_walk(walk)


def start_walk(
    spec: WalkSpec, crane: CraneModel | None = None, progress: bool = False, correction=None
) -> WalkInProgress:
    """Validate ``spec``, build its terrain, simulator, start pose and controller, and start the
    rollout (not yet advanced)."""
    spec.validate()
    if spec.engine != "crane":
        raise ValueError(
            f"start_walk steps crane's own rollout; a walk in engine {spec.engine!r} runs whole "
            "(simulate_walk)"
        )
    crane = crane or default_crane()
    terrain = build_terrain(spec)
    sim = HybridSimulator(crane, terrain, spec.sim_config())
    initial = start_state(spec, sim)
    controller = build_controller(spec, crane, terrain, correction)
    rollout = sim.start(controller, initial, spec.steps, progress)
    return WalkInProgress(spec, sim, terrain, controller, rollout)


def start_state(spec: WalkSpec, sim: HybridSimulator):
    """The run's standing start (:func:`crane_dynamics.gait.standing_start` in the gait's pose, perturbed
    by ``init_noise_rad``), a :class:`~crane_dynamics.simulator.HybridState` at rest."""
    import inspect

    pose = {k: p.default for k, p in inspect.signature(standing_start).parameters.items() if k != "sim"}
    if spec.gait == "timed":
        pose.update(TIMED_START_POSE)
    else:
        cfg = spec.walker_config()
        pose.update(
            stance_knee_rad=cfg.start.stance_knee_rad,
            hip_ahead_m=cfg.start.hip_ahead_m,
            rear_foot_offset_m=cfg.start.rear_foot_m,
        )
    if spec.init_noise_rad > 0:
        # Perturb the pose's parameters, not its coordinates: a perturbed coordinate can push the rear
        # foot into the ground (an immediate toe scuff); re-solving the pose keeps both feet on it.
        d_lean, d_knee = np.random.default_rng(spec.seed).normal(0.0, spec.init_noise_rad, size=2)
        pose["torso_lean_rad"] += d_lean
        pose["stance_knee_rad"] += d_knee
    initial = standing_start(sim, **pose)
    if not np.all(np.isfinite(initial.qp)):
        raise StateError("initial state is not finite")
    return initial


def finish_walk(walk: WalkInProgress) -> WalkRun:
    """End ``walk``'s rollout where it stands and compute all its metrics."""
    return walk_run(walk.spec, walk.rollout.finish(), walk.terrain, walk.controller)


def walk_run(spec: WalkSpec, result: SimResult, terrain: Terrain, controller) -> WalkRun:
    """A finished run with all its metrics, from any engine's :class:`SimResult` (one metric code)."""
    if isinstance(controller, FootholdGait):
        metrics = foothold_walk_metrics(
            result,
            terrain,
            controller.reference_log(),
            controller.foothold_table(),
            spec.steps,
            controller.config.footholds.tolerance_m,
        )
    else:
        metrics = walk_metrics(result, spec.steps)
    contact_filter = getattr(controller, "contact_filter", None)
    if contact_filter is not None:
        stats = contact_filter.stats()
        metrics["contact_filter"] = {**stats, "active_share": stats["active"] / max(stats["calls"], 1)}
    ik_outcomes = getattr(getattr(controller, "_ik", None), "outcomes", None)
    if ik_outcomes is not None:
        # How the swing leg's IK solves ended (SolveStatus values): anything but converged / reached
        # means the reference was the best feasible point, not the swing target.
        metrics["ik_outcomes"] = dict(sorted(ik_outcomes.items()))
    metrics.update(terrain_reach(result, terrain))
    if not metrics["reached_terrain"]:
        metrics["success"] = False  # two steps on level ground are not a walk over stairs
    metrics["spec"] = spec.as_dict()
    metrics["terrain"] = {"name": terrain.name, **terrain.params}
    return WalkRun(spec, result, metrics, terrain, controller)


def terrain_reach(result: SimResult, terrain: Terrain) -> dict:
    """Whether the walk reached its terrain's first feature (stair riser, end of the start platform).

    Returns:
        ``terrain_start_x_m`` (x of the first height change [m]; None on flat ground),
        ``farthest_foothold_x_m`` (largest stance-foot x of the run [m]) and ``reached_terrain``.
    """
    start = float(terrain.breaks_m[0]) if terrain.breaks_m else None
    farthest = float(np.max(result.stance_foot_xz[:, 0])) if len(result.stance_foot_xz) else 0.0
    return {
        "terrain_start_x_m": start,
        "farthest_foothold_x_m": farthest,
        "reached_terrain": start is None or farthest >= start,
    }


def failure_reason(metrics: dict) -> str:
    """Why a run is not a success, in words with the code beside it (``"the robot fell: torso pitch
    0.912 rad (fall)"``), or that it ended before its terrain (metrics of :func:`simulate_walk`; metrics
    written before ``termination_text`` existed get the code's text without the event's detail)."""
    from crane_dynamics.events import reason_text

    if metrics["termination"] == "steps_done" and not metrics.get("reached_terrain", True):
        return (
            f"ended before the terrain: its first feature is at x = {metrics['terrain_start_x_m']:.2f} m, "
            f"the farthest foothold at {metrics['farthest_foothold_x_m']:.2f} m"
        )
    return metrics.get("termination_text") or reason_text(metrics["termination"])


def run_walk(
    spec: WalkSpec, crane: CraneModel | None = None, progress: bool = False
) -> tuple[SimResult, dict]:
    """Simulate one run and compute its metrics (see :func:`simulate_walk` for the controller too)."""
    run = simulate_walk(spec, crane, progress)
    return run.result, run.metrics


def reference_on_samples(result: SimResult, log_t: np.ndarray, log_q_ref: np.ndarray) -> np.ndarray:
    """The joint reference in force over the control period ending at each sample, (N, 4) [rad].

    Sample 0 gets the first reference; NaN where no reference was logged.
    """
    out = np.full((result.t.size, 4), np.nan)
    if len(log_t) == 0:
        return out
    idx = np.searchsorted(np.asarray(log_t), result.t, side="left") - 1
    idx = np.clip(idx, 0, len(log_t) - 1)
    return np.asarray(log_q_ref)[idx]


#: Every file :func:`write_walk` may write (a rerun removes those of them it does not write again).
WALK_FILES = ("trajectory.npz", "metrics.json", "footholds.png", "joint_errors.png", "replay.html")


def write_walk(
    out_dir: str | Path, result: SimResult, metrics: dict, run: WalkRun | None = None, replay: bool = True
) -> dict[str, Path]:
    """Write the run's files into ``out_dir`` (created; its parent must exist).

    Always ``metrics.json`` and ``trajectory.npz``; with ``run`` also (``replay``) ``replay.html``, and for a
    foothold-gait run ``footholds.png`` and ``joint_errors.png`` (the timed gait has no footholds and no
    joint reference log). ``trajectory.npz`` then also
    holds ``q_ref`` (N, 4) [rad] (the reference in force over the control period ending at each sample),
    ``foothold_target_xz`` and ``foothold_achieved_xz`` (K, 2) [m] (NaN: never landed). Any file of
    :data:`WALK_FILES` already in ``out_dir`` that this run does not write is removed; other files stay.
    """
    out = Path(out_dir)
    if not out.parent.exists():
        raise FileNotFoundError(f"output folder's parent {out.parent} does not exist")
    out.mkdir(exist_ok=True)
    arrays = trajectory_arrays(result)
    gait = run.controller if run is not None and isinstance(run.controller, FootholdGait) else None
    if gait is not None:
        log = gait.reference_log()
        table = gait.foothold_table()
        arrays["q_ref"] = reference_on_samples(result, log["t"], log["q_ref"])
        arrays["foothold_target_xz"] = table["target_xz"]
        arrays["foothold_achieved_xz"] = table["achieved_xz"]
    paths = {
        "trajectory": write_npz(out / "trajectory.npz", **arrays),
        "metrics": write_json(out / "metrics.json", metrics),
    }
    if gait is not None:
        from crane_rl.report.plots import foothold_figure, new_axes, plot_joint_errors, save_figure

        name = f"{run.spec.terrain} / {run.spec.controller}"
        fig = foothold_figure(
            run.terrain,
            table["target_xz"],
            table["achieved_xz"],
            gait.config.footholds.tolerance_m,
            title=f"foot placement: {name}",
        )
        save_figure(fig, out / "footholds.png")
        paths["footholds"] = out / "footholds.png"
        startup = gait.config.start.steps
        startup_end = result.impacts[startup - 1].t_s if len(result.impacts) >= startup > 0 else None
        fig = plot_joint_errors(
            new_axes(9.0, 3.5),
            log["t"],
            log["q_ref"],
            log["q"],
            title=f"joint errors: {name}",
            startup_end_s=startup_end,
        )
        save_figure(fig, out / "joint_errors.png")
        paths["joint_errors"] = out / "joint_errors.png"
    if replay and run is not None:
        from crane_rl.report.replay import write_replay

        # Every gait gets its replay; only the foothold gait has footholds (and their plots) to show.
        paths["replay"] = write_replay(
            out / "replay.html",
            result.t,
            arrays["q"],
            result.crane.params,
            run.terrain,
            table["target_xz"] if gait is not None else np.zeros((0, 2)),
        )
    # A rerun into the folder replaces an earlier run's files: the ones it does not write again (a timed
    # gait's plots, replay.html with replay=False) would otherwise sit beside its own as if they were.
    for name in WALK_FILES:
        if out / name not in paths.values():
            (out / name).unlink(missing_ok=True)
    return paths


__all__ = [
    "CONTROLLERS",
    "CORRECTED_CONTROLLERS",
    "ENGINES",
    "GAITS",
    "STAIRS_START_X_M",
    "STONES_FIRST_X_M",
    "STONE_COUNT",
    "STONE_WIDTH_M",
    "WALK_FILES",
    "WalkInProgress",
    "WalkRun",
    "WalkSpec",
    "build_controller",
    "build_terrain",
    "finish_walk",
    "reference_on_samples",
    "run_walk",
    "simulate_walk",
    "start_state",
    "start_walk",
    "walk_run",
    "write_walk",
]
