"""Cost of the closed-loop residual (pytest-benchmark; never a timed assert).

Run with ``pytest tests/benchmarks/test_residual_benchmark.py --benchmark-enable``; in the normal test
run (``--benchmark-disable``) each body runs once as a smoke test. Compare the ``walk`` group's rows: the
same 6-step walk with plain HF, the paper's offline corrector (HFCDDPG) and the residual (HFCDDPG-CL).
"""

from __future__ import annotations

import numpy as np
import pytest

from crane_rl.walking.residual import OBSERVATION_NAMES, load_residual_policy
from crane_rl.walking.walks import WalkSpec, run_walk


def test_residual_policy_call(benchmark) -> None:
    """One decision of the shipped policy (numpy MLP, 7 -> 64 -> 64 -> 2)."""
    benchmark.group = "residual-policy"
    policy = load_residual_policy()
    obs = np.linspace(-1.0, 1.0, len(OBSERVATION_NAMES))
    out = benchmark(policy, obs)
    assert out.shape == (2,)


@pytest.mark.parametrize("controller", ["hf", "hfcddpg", "hfcddpg-cl"])
def test_walk_with_correction(benchmark, controller: str) -> None:
    """A 6-touchdown walk on 0.3 m stones; the real-time factor is sim time / wall time."""
    benchmark.group = "walk"
    spec = WalkSpec(terrain="stones", step_length_m=0.3, steps=6, controller=controller)
    _, metrics = benchmark.pedantic(run_walk, args=(spec,), rounds=1, iterations=1)
    benchmark.extra_info["sim_time_s"] = metrics["sim_time_s"]
    assert metrics["success"]


@pytest.mark.parametrize("backend", ["fast", "reference"])
@pytest.mark.parametrize("num_walkers", [1, 8])
def test_residual_env_decisions(benchmark, num_walkers: int, backend: str) -> None:
    """80 walker-decisions (10 ms each) of the residual's training environment, zero actions, walks reset
    as they end; per walker-decision = time / 80."""
    import torch

    from crane_rl.closed_loop.residual_env import ResidualWalkEnv, default_config

    benchmark.group = "residual-env"
    benchmark.extra_info["walker_decisions_per_round"] = 80
    env = ResidualWalkEnv(default_config(backend=backend), num_walkers=num_walkers, seed=0)
    state = {"td": env.reset()}
    action = torch.zeros(num_walkers, 2)

    def decisions() -> None:
        td = state["td"]
        for _ in range(80 // num_walkers):
            _, td = env.step_and_maybe_reset(td.set("action", action))
        state["td"] = td

    benchmark.pedantic(decisions, rounds=3 if backend == "fast" else 1, iterations=1)
