"""The fast backend compiles only the exact classes its compiled code mirrors: a user's subclass (or an
instance with a method replaced) walks on the reference loop, the same as on the reference backend, and one
line says so."""

from __future__ import annotations

import types
import warnings

import numpy as np
import pytest

from crane_dynamics.fast import compiled_form
from crane_dynamics.fast.compiled_form import ReferenceLoopWarning, mirrors
from crane_dynamics.gait import TimedGait, timed_gait_start
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import flat
from crane_rl.walking.walker import FootholdGait
from crane_rl.walking.walker_config import default_walker_config


@pytest.fixture(autouse=True)
def _fresh_notices(monkeypatch):
    monkeypatch.setattr(compiled_form, "_said_reference_loop", set())
    monkeypatch.setattr(compiled_form, "_said_no_form", set(), raising=False)  # "... has no compiled form"


class Offset(FootholdGait):
    """A user's walker: the foothold reference with the first hip 0.05 rad further."""

    def reference(self, state, sim):
        q_ref, v_ref, phase = super().reference(state, sim)
        q_ref = np.array(q_ref, dtype=float)
        q_ref[0] += 0.05
        return q_ref, v_ref, phase


class LeaningTimedGait(TimedGait):
    def reference(self, state, sim):
        q_ref, v_ref = super().reference(state, sim)
        return q_ref + np.array([0.05, 0.0, 0.0, 0.0]), v_ref


def _walk(crane, make_gait, backend: str, steps: int, *, foothold: bool = True):
    from crane_dynamics.gait import standing_start

    terrain = flat()
    sim = HybridSimulator(crane, terrain, SimConfig(backend=backend, max_time_s=8.0))
    gait = make_gait(terrain)
    start = standing_start(sim) if foothold else timed_gait_start(sim)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = sim.run(gait, start, n_steps=steps)
    notices = [str(w.message) for w in caught if issubclass(w.category, ReferenceLoopWarning)]
    return result, notices, gait, sim


def _same_walk(ref, fast):
    assert (fast.termination, fast.steps, len(fast.t)) == (ref.termination, ref.steps, len(ref.t))
    np.testing.assert_allclose(fast.qp, ref.qp, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.tau, ref.tau, rtol=0, atol=1e-7)


def _hf_walker(cls=FootholdGait):
    return lambda terrain: cls(terrain, default_walker_config({"control.controller": "hf"}))


def test_a_walker_subclass_walks_the_same_on_both_backends(crane):
    ref, ref_notices, _, _ = _walk(crane, _hf_walker(Offset), "reference", 6)
    fast, notices, gait, sim = _walk(crane, _hf_walker(Offset), "fast", 6)
    assert ref.steps == 6
    _same_walk(ref, fast)
    assert gait.compiled(sim) is None
    assert len(notices) == 1 and "Offset" in notices[0] and "reference loop" in notices[0], notices
    assert not ref_notices  # the reference backend compiles nothing, so it has nothing to say
    # The walker it overrides still runs compiled (and differs: the override is not a no-op).
    plain, plain_notices, plain_gait, plain_sim = _walk(crane, _hf_walker(), "fast", 6)
    assert plain_gait.compiled(plain_sim) is not None and not plain_notices
    assert len(plain.t) != len(fast.t) or not np.allclose(plain.qp, fast.qp)


def test_a_replaced_controller_torque_runs_on_the_reference_loop(crane):
    """An HF controller whose ``torque`` is replaced on the instance (a scaled law): the compiled HF would not
    run it, so the walk is Python's on the fast backend too."""

    def scaled(terrain):
        gait = _hf_walker()(terrain)
        for controller in gait.joint_controllers:
            original = controller.torque
            controller.torque = lambda *args, original=original: 0.9 * original(*args)
        return gait

    ref, _, _, _ = _walk(crane, scaled, "reference", 4)
    fast, notices, _, _ = _walk(crane, scaled, "fast", 4)
    _same_walk(ref, fast)
    assert len(notices) == 1 and "HFController with torque replaced" in notices[0], notices


@pytest.mark.parametrize("patched", [False, True])
def test_a_timed_gait_subclass_or_patched_instance_walks_the_same(crane, patched):
    def make(terrain):
        if not patched:
            return LeaningTimedGait()
        gait = TimedGait()
        original = gait.reference
        gait.reference = types.MethodType(
            lambda self, state, sim: (original(state, sim)[0] + 0.05, original(state, sim)[1]), gait
        )
        return gait

    ref, _, _, _ = _walk(crane, make, "reference", 4, foothold=False)
    fast, notices, gait, sim = _walk(crane, make, "fast", 4, foothold=False)
    _same_walk(ref, fast)
    assert gait.compiled(sim) is None
    name = "TimedGait with reference replaced" if patched else "LeaningTimedGait (a subclass of TimedGait)"
    assert len(notices) == 1 and name in notices[0], notices


def test_the_notice_is_said_once_per_class():
    class MyTimed(TimedGait):
        pass

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert not mirrors(MyTimed(), TimedGait)
        assert not mirrors(MyTimed(), TimedGait)
        assert mirrors(TimedGait(), TimedGait)
        assert not mirrors(object(), TimedGait)  # unrelated: no compiled form, nothing to say
    assert len(caught) == 1 and issubclass(caught[0].category, ReferenceLoopWarning)
