"""Speed of the closed loop: simulated seconds per wall second, and where the time goes.

* :func:`measure_timed_walk`: the PD timed gait on flat ground at 1 kHz on one backend (µs per control
  period and real-time factor); :func:`measure_mujoco_pd` the outside anchor, MuJoCo's RK4 on the same
  pinned chain with a numpy PD (None when ``mujoco`` is not installed);
* :func:`measure_batch`: ``n`` compiled walkers stepped one period per call (µs per walker-step);
* :func:`measure_closed_loop`: the reference loop twice, once plain and once with timers around the
  dynamics (RK4 + ABA) and the controller, so the per-period cost splits into dynamics, controller and
  glue (events, bookkeeping, recording).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from crane_dynamics.gait import TimedGait, timed_gait_start
from crane_dynamics.model import default_crane
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import flat


@dataclass
class LoopTiming:
    """Result of :func:`measure_closed_loop` (times per control step in microseconds)."""

    integrator: str
    sim_time_s: float
    wall_time_s: float
    control_steps: int
    dynamics_us: float
    controller_us: float
    glue_us: float

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s

    @property
    def total_us(self) -> float:
        return self.dynamics_us + self.controller_us + self.glue_us

    def as_dict(self) -> dict:
        return {
            "integrator": self.integrator,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "realtime_factor": self.realtime_factor,
            "control_steps": self.control_steps,
            "per_step_us": {
                "dynamics": self.dynamics_us,
                "controller": self.controller_us,
                "glue": self.glue_us,
                "total": self.total_us,
            },
        }


def _make(integrator: str, sim_time_s: float, backend: str = "reference"):
    sim = HybridSimulator(
        default_crane(), flat(), SimConfig(integrator=integrator, max_time_s=sim_time_s, backend=backend)
    )
    return sim, timed_gait_start(sim), TimedGait()


@dataclass
class WalkerTiming:
    """One row of ``crane sim-bench``: a walker on a backend, per 1 kHz control period."""

    walker: str
    backend: str
    sim_time_s: float
    wall_time_s: float
    control_steps: int

    @property
    def us_per_step(self) -> float:
        return self.wall_time_s / max(self.control_steps, 1) * 1e6

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s

    def as_dict(self) -> dict:
        return {
            "walker": self.walker,
            "backend": self.backend,
            "us_per_step": self.us_per_step,
            "realtime_factor": self.realtime_factor,
            "sim_time_s": self.sim_time_s,
            "control_steps": self.control_steps,
        }


def measure_timed_walk(backend: str, sim_time_s: float = 5.0) -> WalkerTiming:
    """The PD timed gait on flat ground for ``sim_time_s`` [s] on ``backend`` (after a warm-up run that
    builds the compiled library)."""
    sim, initial, gait = _make("rk4", min(sim_time_s, 0.5), backend)
    sim.run(gait, initial)  # warm-up: code generation, compile or cache load
    sim, initial, gait = _make("rk4", sim_time_s, backend)
    result = sim.run(gait, initial)
    return WalkerTiming("pd-timed", backend, float(result.t[-1]), result.wall_time_s, len(result.t) - 1)


def measure_mujoco_pd(sim_time_s: float = 5.0) -> WalkerTiming | None:
    """MuJoCo (RK4, 1 ms) stepping the same pinned chain under a numpy PD about the timed gait's start
    pose, with gravity compensation from MuJoCo's own bias forces; None without ``mujoco``."""
    try:
        import mujoco
    except ImportError:
        return None
    from crane_dynamics.fast.mujoco_model import mjcf
    from crane_dynamics.gait import default_walking_pd

    crane = default_crane()
    model = mujoco.MjModel.from_xml_string(mjcf(crane.pinned))
    data = mujoco.MjData(model)
    sim, initial, _ = _make("rk4", sim_time_s)
    data.qpos[:] = initial.qp
    pd = default_walking_pd()
    q_ref = initial.qp[1:].copy()
    steps = int(round(sim_time_s / model.opt.timestep))
    t0 = time.perf_counter()
    for _ in range(steps):
        tau = pd.kp * (q_ref - data.qpos[1:]) - pd.kd * data.qvel[1:]
        data.ctrl[:] = np.clip(tau + data.qfrc_bias[1:], -50.0, 50.0)
        mujoco.mj_step(model, data)
    wall = time.perf_counter() - t0
    return WalkerTiming("pd-timed", "mujoco", steps * model.opt.timestep, wall, steps)


def measure_batch(n: int, calls: int = 200) -> dict:
    """``n`` compiled PD walkers from the timed gait's start, one control period per call, for ``calls``
    calls (the first 0.2 s of a step: no touchdown); µs per committed walker-step."""
    from crane_dynamics.fast.timed import BatchedTicks

    sim, initial, gait = _make("rk4", 10.0, "fast")
    gait.reset(initial, sim)
    batch = BatchedTicks(sim, gait.compiled(sim), initial, n)
    batch.step()  # warm-up
    committed = 0
    t0 = time.perf_counter()
    for _ in range(calls):
        committed += batch.step()
    wall = time.perf_counter() - t0
    return {"n": n, "us_per_walker_step": wall / max(committed, 1) * 1e6, "walker_steps": committed}


def measure_closed_loop(sim_time_s: float = 5.0, integrator: str = "rk4") -> LoopTiming:
    """Time the default 1 kHz PD walking loop on flat ground.

    Args:
        sim_time_s: simulated duration [s] (the gait walks; no fall in the default loop).
        integrator: ``"rk4"`` or ``"semi-implicit-euler"``.
    """
    sim, initial, gait = _make(integrator, sim_time_s)
    result = sim.run(gait, initial)
    plain_wall = result.wall_time_s
    sim_time = float(result.t[-1])

    # Instrumented run: wrap the two big pieces with timers (the wrappers add a small cost per call).
    sim, initial, gait = _make(integrator, sim_time_s)
    spent = {"dynamics": 0.0, "controller": 0.0, "steps": 0}
    integrate, torque = sim.integrate, gait.torque

    def timed_integrate(*args, **kwargs):
        t0 = time.perf_counter()
        out = integrate(*args, **kwargs)
        spent["dynamics"] += time.perf_counter() - t0
        return out

    def timed_torque(*args, **kwargs):
        t0 = time.perf_counter()
        out = torque(*args, **kwargs)
        spent["controller"] += time.perf_counter() - t0
        spent["steps"] += 1
        return out

    sim.integrate = timed_integrate  # type: ignore[method-assign]
    gait.torque = timed_torque  # type: ignore[method-assign]
    timed = sim.run(gait, initial)
    steps = max(spent["steps"], 1)
    dynamics_us = spent["dynamics"] / steps * 1e6
    controller_us = spent["controller"] / steps * 1e6
    glue_us = timed.wall_time_s / steps * 1e6 - dynamics_us - controller_us
    return LoopTiming(integrator, sim_time, plain_wall, steps, dynamics_us, controller_us, glue_us)


def format_rows(rows: list[WalkerTiming], batch: list[dict]) -> str:
    """The walker rows and the batch rows as two small tables."""
    width = max([len("walker"), *(len(r.walker) for r in rows)]) + 2
    lines = [f"{'walker':<{width}}{'backend':<11}{'us/step':>10}{'real-time x':>13}"]
    lines += [
        f"{r.walker:<{width}}{r.backend:<11}{r.us_per_step:>10.1f}{r.realtime_factor:>13.1f}" for r in rows
    ]
    lines += ["", f"{'batch n':<14}{'us/walker-step':>16}"]
    lines += [f"{b['n']:<14}{b['us_per_walker_step']:>16.2f}" for b in batch]
    return "\n".join(lines)


def format_timing(rows: list[LoopTiming]) -> str:
    """A small table of timings."""
    lines = [
        f"{'integrator':<22}{'real-time x':>12}{'dynamics us':>13}{'controller us':>15}"
        f"{'glue us':>10}{'total us':>10}",
    ]
    for r in rows:
        lines.append(
            f"{r.integrator:<22}{r.realtime_factor:>12.1f}{r.dynamics_us:>13.1f}{r.controller_us:>15.1f}"
            f"{r.glue_us:>10.1f}{r.total_us:>10.1f}"
        )
    return "\n".join(lines)
