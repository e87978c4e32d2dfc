"""Speed of the closed loop: simulated seconds per wall second, and where the time goes.

``measure_closed_loop`` runs the default PD walking loop on flat ground at 1 kHz control twice: once
plain (the real-time factor) and once with timers around the dynamics (RK4 + ABA) and the controller,
so the per-control-step cost splits into dynamics, controller and glue (events, bookkeeping, recording).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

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


def _make(integrator: str, sim_time_s: float):
    sim = HybridSimulator(default_crane(), flat(), SimConfig(integrator=integrator, max_time_s=sim_time_s))
    return sim, timed_gait_start(sim), TimedGait()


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

    # Instrumented run: wrap the two big pieces with timers (the wrapper costs ~0.2 us per call).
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
