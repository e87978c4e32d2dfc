"""Closed-loop walking runs: terrain + walking controller + simulator, and the files they write.

This is where planner, IK and joint controller meet (``crane_dynamics`` knows nothing of IK or RL).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crane_dynamics.exceptions import StateError
from crane_dynamics.gait import TimedGait, standing_start
from crane_dynamics.io import write_json, write_npz
from crane_dynamics.metrics import trajectory_arrays, walk_metrics
from crane_dynamics.model import CraneModel, default_crane
from crane_dynamics.simulator import HybridSimulator, SimConfig, SimResult
from crane_dynamics.terrain import TERRAINS, Terrain, make_terrain

CONTROLLERS = ("pd",)


@dataclass
class WalkSpec:
    """One walking run.

    Attributes:
        terrain: terrain name (``flat``, ``stairs``, ``stones``, ``random-stones``).
        steps: touchdowns to simulate.
        controller: joint-level controller name.
        seed: seeds the random terrain and the initial-state perturbation.
        height_m: stair height [m] (stairs).
        step_length_m: stone spacing / stair tread [m] (stones, stairs).
        init_noise_rad: std of a seeded perturbation of the initial joint angles [rad].
        control_dt_s: control period [s].
        integrator: ``rk4`` or ``semi-implicit-euler``.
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

    def validate(self) -> None:
        if self.terrain not in TERRAINS:
            raise ValueError(f"unknown terrain {self.terrain!r}; valid terrains: {', '.join(TERRAINS)}")
        if self.controller not in CONTROLLERS:
            raise ValueError(f"unknown controller {self.controller!r}; valid controllers: {', '.join(CONTROLLERS)}")
        if not isinstance(self.steps, int) or self.steps < 1:
            raise ValueError(f"steps must be a positive integer, got {self.steps!r}")
        for name in ("height_m", "step_length_m"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (math.isfinite(self.init_noise_rad) and self.init_noise_rad >= 0):
            raise ValueError(f"init_noise_rad must be >= 0, got {self.init_noise_rad!r}")


def build_terrain(spec: WalkSpec) -> Terrain:
    """The terrain of a run."""
    params: dict = {}
    if spec.terrain == "stairs":
        if spec.height_m is not None:
            params["height_m"] = spec.height_m
        if spec.step_length_m is not None:
            params["tread_m"] = spec.step_length_m
    elif spec.terrain == "stones":
        if spec.step_length_m is not None:
            params["step_length_m"] = spec.step_length_m
    elif spec.terrain == "random-stones":
        params["seed"] = spec.seed
    return make_terrain(spec.terrain, **params)


def build_controller(spec: WalkSpec, crane: CraneModel):
    """The walking controller of a run."""
    return TimedGait()


def run_walk(spec: WalkSpec, crane: CraneModel | None = None, progress: bool = False) -> tuple[SimResult, dict]:
    """Simulate one run and compute its metrics."""
    spec.validate()
    crane = crane or default_crane()
    terrain = build_terrain(spec)
    sim = HybridSimulator(
        crane, terrain,
        SimConfig(control_dt_s=spec.control_dt_s, integrator=spec.integrator, max_time_s=2.0 * spec.steps + 5.0),
    )
    initial = standing_start(sim)
    if spec.init_noise_rad > 0:
        rng = np.random.default_rng(spec.seed)
        initial.qp = initial.qp + rng.normal(0.0, spec.init_noise_rad, size=5) * np.array([0, 1, 1, 1, 1])
    if not np.all(np.isfinite(initial.qp)):
        raise StateError("initial state is not finite")
    controller = build_controller(spec, crane)
    result = sim.run(controller, initial, n_steps=spec.steps, progress=progress)
    metrics = walk_metrics(result, spec.steps)
    metrics["spec"] = spec.__dict__.copy()
    metrics["terrain"] = {"name": terrain.name, **terrain.params}
    return result, metrics


def write_walk(out_dir: str | Path, result: SimResult, metrics: dict) -> dict[str, Path]:
    """Write ``metrics.json`` and ``trajectory.npz`` into ``out_dir`` (created; parent must exist)."""
    out = Path(out_dir)
    if not out.parent.exists():
        raise FileNotFoundError(f"output folder's parent {out.parent} does not exist")
    out.mkdir(exist_ok=True)
    return {
        "trajectory": write_npz(out / "trajectory.npz", **trajectory_arrays(result)),
        "metrics": write_json(out / "metrics.json", metrics),
    }
