"""Closed-loop simulator speed (pytest-benchmark; never a timed assert).

Run: ``pytest tests/benchmarks/test_simulator_benchmark.py --benchmark-enable -s``; ``crane sim-bench``
prints the same real-time factor and split.
"""

from __future__ import annotations

import numpy as np
import pytest

from crane_dynamics.benchmark import format_timing, measure_closed_loop
from crane_dynamics.gait import TimedGait, timed_gait_start
from crane_dynamics.model import default_crane
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import flat


@pytest.fixture(scope="module")
def sim_and_state():
    sim = HybridSimulator(default_crane(), flat(), SimConfig(max_time_s=1.0))
    return sim, timed_gait_start(sim)


@pytest.mark.parametrize("backend", ["reference", "fast"])
@pytest.mark.parametrize("integrator", ["rk4", "semi-implicit-euler"])
def test_closed_loop_one_second(benchmark, integrator, backend):
    """One simulated second of 1 kHz PD walking on flat ground."""
    benchmark.group = "closed loop, 1 s simulated"
    config = SimConfig(max_time_s=1.0, integrator=integrator, backend=backend)
    sim = HybridSimulator(default_crane(), flat(), config)
    initial = timed_gait_start(sim)
    result = benchmark(lambda: sim.run(TimedGait(), initial))
    # Touchdowns are located off the 1 ms grid, so the last sample lies within one period past 1 s.
    assert 1.0 - 1e-9 <= result.t[-1] < 1.0 + 1e-3
    if backend == "reference":
        timing = measure_closed_loop(1.0, integrator)
        benchmark.extra_info.update(timing.as_dict())
        print("\n" + format_timing([timing]))


@pytest.mark.parametrize("n", [1, 64])
def test_batched_compiled_walkers(benchmark, n):
    """n compiled PD walkers, one control period per call (``crane sim-bench`` prints the ratio)."""
    from crane_dynamics.fast.timed import BatchedTicks

    benchmark.group = "batched walkers, one period"
    sim = HybridSimulator(default_crane(), flat(), SimConfig(max_time_s=10.0))
    initial = timed_gait_start(sim)
    gait = TimedGait()
    gait.reset(initial, sim)
    batch = BatchedTicks(sim, gait.compiled(sim), initial, n)
    committed = benchmark(batch.step)
    assert 0 <= committed <= n


@pytest.mark.parametrize("piece", ["rk4_step", "controller", "clearance"])
def test_per_step_pieces(benchmark, sim_and_state, piece):
    """Cost of the pieces of one control step."""
    benchmark.group = "per control step"
    sim, state = sim_and_state
    gait = TimedGait()
    gait.reset(state, sim)
    tau_p = np.zeros(5)
    fn = {
        "rk4_step": lambda: sim.integrate(state.qp, state.vp, tau_p, 1e-3),
        "controller": lambda: gait.torque(state, sim),
        "clearance": lambda: sim.clearance(state.qp, state.stance_foot_xz),
    }[piece]
    benchmark(fn)
