"""The rollout in pieces: ``start`` + ``advance(until_t_s)`` + ``finish`` equals ``run``."""

from __future__ import annotations

import numpy as np
import pytest

from crane_dynamics.gait import TimedGait, timed_gait_start
from crane_dynamics.model import default_crane
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import flat


@pytest.mark.parametrize("backend", ["reference", "fast"])
def test_advancing_in_10_ms_pieces_equals_one_run(backend):
    sim = HybridSimulator(default_crane(), flat(), SimConfig(max_time_s=4.0, backend=backend))
    whole = sim.run(TimedGait(), timed_gait_start(sim), n_steps=5)
    rollout = sim.start(TimedGait(), timed_gait_start(sim), n_steps=5)
    until, calls = 0.0, 0
    while not rollout.done:
        until += 0.01
        rollout.advance(until)
        calls += 1
        assert rollout.done or rollout.state.t_s >= until - 1e-12  # never stops short of the mark
        assert rollout.state.t_s < until + sim.config.control_dt_s + 1e-12  # nor a period past it
    pieces = rollout.finish()
    assert calls > 100
    assert (pieces.termination, pieces.steps, len(pieces.t)) == (whole.termination, whole.steps, len(whole.t))
    tol = 0.0 if backend == "reference" else 1e-9  # chunk boundaries may move a period to Python
    np.testing.assert_allclose(pieces.t, whole.t, rtol=0, atol=tol)
    np.testing.assert_allclose(pieces.qp, whole.qp, rtol=0, atol=tol)
    np.testing.assert_allclose(pieces.grf, whole.grf, rtol=0, atol=1e3 * tol)
    assert [e.kind for e in pieces.events] == [e.kind for e in whole.events]


def test_a_finished_rollout_does_not_advance():
    sim = HybridSimulator(default_crane(), flat(), SimConfig(max_time_s=0.05))
    rollout = sim.start(TimedGait(), timed_gait_start(sim))
    assert rollout.advance() and rollout.termination == "time_limit"
    n = len(rollout.samples)
    assert rollout.advance(10.0) and len(rollout.samples) == n
    assert rollout.finish().events[-1].kind == "time_limit"
