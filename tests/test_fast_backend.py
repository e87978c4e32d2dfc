"""The fast backend against the reference loop: tick by tick from the same state, and whole walks."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from crane_dynamics.fast import build, jit
from crane_dynamics.gait import TimedGait, timed_gait_start
from crane_dynamics.simulator import HybridSimulator, HybridState, SimConfig
from crane_dynamics.terrain import flat, make_terrain

TICK_TOL = 1e-9

TERRAINS = {
    "flat": flat,
    "stairs-up-down": lambda: make_terrain(
        "stairs", height_m=0.02, steps_up=2, landing_treads=1, steps_down=2
    ),
    "stones": lambda: make_terrain("stones", step_length_m=0.35, count=6, width_m=0.12, first_x_m=0.5),
}


def _gait(controller: str = "pd") -> TimedGait:
    if controller == "hf":
        from crane_dynamics.controllers.hf import HFController

        return TimedGait(joint_controller=HFController())
    return TimedGait()


def _walk(crane, terrain, backend: str, steps: int = 8, controller: str = "pd", **config):
    sim = HybridSimulator(crane, terrain, SimConfig(max_time_s=6.0, backend=backend, **config))
    return sim, sim.run(_gait(controller), timed_gait_start(sim), n_steps=steps)


@pytest.mark.parametrize(
    "terrain, controller", [(t, "pd") for t in TERRAINS] + [("flat", "hf"), ("stairs-up-down", "hf")]
)
def test_compiled_ticks_match_the_reference_tick_by_tick(crane, terrain, controller):
    """From every recorded state of a reference walk, one compiled tick gives the reference's next sample
    (state, torque and the start force) to 1e-9; a tick it declines is one where a guard is near."""
    sim, ref = _walk(crane, TERRAINS[terrain](), "reference", controller=controller)
    gait = _gait(controller)
    ticks = gait.compiled(sim).ticks(sim)
    impact_at = {imp.sample_index for imp in ref.impacts}
    armed, committed, declined, step_start, step_index = False, 0, 0, 0.0, 0
    gait.reset(HybridState(ref.qp[0], ref.vp[0], int(ref.stance[0]), ref.stance_foot_xz[0]), sim)
    for i in range(len(ref.t) - 1):
        state = HybridState(
            ref.qp[i].copy(),
            ref.vp[i].copy(),
            int(ref.stance[i]),
            ref.stance_foot_xz[i].copy(),
            ref.t[i],
            step_start,
            step_index,
        )
        if i in impact_at:  # post-impact sample: a new step starts here
            step_start, step_index, armed = ref.t[i], step_index + 1, False
            state.step_start_s, state.step_index = step_start, step_index
            gait.on_touchdown(state, sim)
        if i + 1 in impact_at:  # the tick that touches down is the reference's by design
            continue
        n = ticks.run(state, armed, 1)
        if n == 0:
            declined += 1
        else:
            committed += 1
            np.testing.assert_allclose(ticks.qp[0], ref.qp[i + 1], rtol=0, atol=TICK_TOL)
            np.testing.assert_allclose(ticks.vp[0], ref.vp[i + 1], rtol=0, atol=TICK_TOL)
            np.testing.assert_allclose(ticks.tau[0], ref.tau[i + 1], rtol=0, atol=TICK_TOL * 50)
            np.testing.assert_allclose(ticks.force[0], ref.grf[i], rtol=0, atol=TICK_TOL * 100)
            assert ticks.t[0] == pytest.approx(ref.t[i + 1], abs=1e-12)
        gap = sim.clearance(ref.qp[i + 1], ref.stance_foot_xz[i + 1])[0]
        armed = armed or gap > sim.config.arm_height_m
    assert committed > 0.97 * (len(ref.t) - 1), (committed, declined)
    print(f"{terrain} {controller}: {committed} ticks compared, {declined} declined")


@pytest.mark.parametrize("terrain, controller", [(t, "pd") for t in TERRAINS] + [("flat", "hf")])
def test_whole_timed_walks_agree(crane, terrain, controller):
    _, ref = _walk(crane, TERRAINS[terrain](), "reference", controller=controller)
    _, fast = _walk(crane, TERRAINS[terrain](), "fast", controller=controller)
    assert fast.termination == ref.termination
    assert fast.steps == ref.steps and len(fast.t) == len(ref.t)
    np.testing.assert_allclose([i.t_s for i in fast.impacts], [i.t_s for i in ref.impacts], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.qp, ref.qp, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.vp, ref.vp, rtol=0, atol=1e-8)
    np.testing.assert_allclose(fast.grf, ref.grf, rtol=0, atol=1e-7)
    assert [e.kind for e in fast.events] == [e.kind for e in ref.events]


def test_a_failing_walk_fails_the_same_way(crane):
    """A gait too fast for its step ends with the same event at the same time on both backends."""
    terrain = make_terrain("stairs", height_m=0.06, steps_up=3, landing_treads=1, steps_down=0)
    _, ref = _walk(crane, terrain, "reference", steps=10)
    _, fast = _walk(crane, terrain, "fast", steps=10)
    assert ref.fell, ref.termination
    assert (fast.termination, len(fast.t)) == (ref.termination, len(ref.t))
    assert fast.events[-1].t_s == pytest.approx(ref.events[-1].t_s, abs=1e-9)


def test_record_mode_records_the_same_forces(crane):
    _, ref = _walk(crane, flat(), "reference", steps=4, physics_checks="record", contact_model="pinned")
    _, fast = _walk(crane, flat(), "fast", steps=4, physics_checks="record", contact_model="pinned")
    assert len(fast.t) == len(ref.t)
    np.testing.assert_allclose(fast.grf, ref.grf, rtol=0, atol=1e-7)


def test_time_limit_is_the_reference_one(crane):
    sim_cfg = dict(max_time_s=1.2345)
    results = []
    for backend in ("reference", "fast"):
        sim = HybridSimulator(crane, flat(), SimConfig(backend=backend, **sim_cfg))
        results.append(sim.run(TimedGait(), timed_gait_start(sim)))
    assert results[0].termination == results[1].termination == "time_limit"
    assert results[0].t[-1] == pytest.approx(results[1].t[-1], abs=1e-12)
    assert len(results[0].t) == len(results[1].t)


def test_fast_is_the_default_and_a_controller_without_compiled_form_runs_the_reference(crane):
    """A user's own joint controller has no compiled form: the fast backend runs the reference loop, bit
    for bit."""
    from crane_dynamics.controllers.pd import PDController
    from crane_dynamics.gait import default_walking_pd

    class MyPD(PDController):
        pass

    assert SimConfig().backend == "fast"
    out = []
    for backend in ("reference", "fast"):
        sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=1.0, backend=backend))
        pd = default_walking_pd()
        gait = TimedGait(joint_controller=MyPD(kp=pd.kp, kd=pd.kd))
        assert gait.compiled(sim) is None
        out.append(sim.run(gait, timed_gait_start(sim), n_steps=2))
    assert np.array_equal(out[0].qp, out[1].qp) and np.array_equal(out[0].t, out[1].t)


def test_without_numba_the_reference_runs_with_one_warning(crane, monkeypatch):
    """The kernels cannot be compiled (numba missing): the rollout runs the reference loop, bit for bit, and
    says so once."""
    monkeypatch.setattr(jit, "_built", {})
    monkeypatch.setattr(build, "_warned", False)
    monkeypatch.setitem(__import__("sys").modules, "numba", None)  # import numba raises ImportError
    sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=0.5, backend="fast"))
    with pytest.warns(RuntimeWarning, match="needs numba.*reference backend instead"):
        fast = sim.run(TimedGait(), timed_gait_start(sim))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # said once
        HybridSimulator(crane, flat(), SimConfig(max_time_s=0.1, backend="fast")).run(
            TimedGait(), timed_gait_start(sim)
        )
    sim_ref = HybridSimulator(crane, flat(), SimConfig(max_time_s=0.5, backend="reference"))
    ref = sim_ref.run(TimedGait(), timed_gait_start(sim_ref))
    assert np.array_equal(fast.qp, ref.qp)


def test_without_numba_the_foothold_walker_runs_the_reference_with_one_warning(crane, monkeypatch):
    """The foothold walker's kernels cannot be compiled (numba missing): it runs the reference loop, bit
    for bit, and says so once."""
    from crane_dynamics.gait import standing_start
    from crane_rl.walking.walker import FootholdGait
    from crane_rl.walking.walker_config import default_walker_config

    monkeypatch.setattr(jit, "_built", {})
    monkeypatch.setattr(build, "_warned", False)
    monkeypatch.setitem(__import__("sys").modules, "numba", None)  # import numba raises ImportError
    runs = []
    for backend in ("fast", "reference"):
        terrain = flat()
        sim = HybridSimulator(crane, terrain, SimConfig(max_time_s=0.4, backend=backend))
        gait = FootholdGait(terrain, default_walker_config({"control.controller": "hf"}))
        if backend == "fast":
            with pytest.warns(RuntimeWarning, match="needs numba.*reference backend instead"):
                runs.append(sim.run(gait, standing_start(sim)))
        else:
            runs.append(sim.run(gait, standing_start(sim)))
    assert np.array_equal(runs[0].qp, runs[1].qp)


def test_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="unknown backend 'gpu'; valid: fast, reference"):
        SimConfig(backend="gpu")


def test_sim_bench_json_has_the_rows(tmp_path):
    import json

    from crane_rl.cli import main

    out = tmp_path / "bench.json"
    assert main(["sim-bench", "--sim-time", "0.3", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    pairs = {(r["walker"], r["backend"]) for r in data["rows"]}
    assert {
        ("pd-timed", "reference"),
        ("pd-timed", "fast"),
        ("hf-foothold", "reference"),
        ("hf-foothold", "fast"),
        ("hf-stairs-0.03", "reference"),
        ("hf-stairs-0.03", "fast"),
    } <= pairs
    for row in data["rows"]:
        assert row["us_per_step"] > 0 and row["realtime_factor"] > 0, row
    assert [b["n"] for b in data["batch"]] == [1, 8, 64, 256]
    assert all(b["us_per_walker_step"] > 0 and b["walker_steps"] > 0 for b in data["batch"])
    env = {(e["backend"], e["n"]) for e in data["env"]}
    assert env == {("fast", 1), ("fast", 8), ("fast", 64), ("reference", 8)}
    assert all(e["env"] == "residual" and e["us_per_walker_decision"] > 0 for e in data["env"])


def test_crane_walk_gives_the_same_metrics_on_both_backends(tmp_path):
    """The command line: ``crane walk --backend fast`` and ``--backend reference`` write the same
    metrics (wall time and real-time factor aside)."""
    import json

    from crane_rl.cli import main

    metrics = {}
    for backend in ("reference", "fast"):
        out = tmp_path / backend
        args = ["walk", "--terrain", "stairs", "--controller", "hf", "--steps", "4", "--no-replay"]
        assert main([*args, "--backend", backend, "--out", str(out)]) == 0
        metrics[backend] = json.loads((out / "metrics.json").read_text())
    for m in metrics.values():
        for key in ("wall_time_s", "realtime_factor"):
            m.pop(key, None)
        m["spec"].pop("backend")
    assert metrics["fast"].keys() == metrics["reference"].keys()
    flat_fast, flat_ref = _numbers(metrics["fast"]), _numbers(metrics["reference"])
    assert flat_fast.keys() == flat_ref.keys()
    for key, value in flat_ref.items():
        assert flat_fast[key] == pytest.approx(value, abs=1e-7), key


def _numbers(tree, prefix=""):
    out = {}
    if isinstance(tree, dict):
        for k, v in tree.items():
            out.update(_numbers(v, f"{prefix}{k}."))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out.update(_numbers(v, f"{prefix}{i}."))
    elif isinstance(tree, bool) or tree is None or isinstance(tree, str):
        out[prefix] = tree
    elif isinstance(tree, int | float):
        out[prefix] = float(tree)
    return out


def test_concurrent_compiles_into_one_cache_both_succeed(tmp_path):
    """Two processes compiling the kernels into an empty cache at once (as a process pool's workers do):
    both run, with the same numbers, and a third process loads the cache without compiling."""
    import subprocess
    import sys

    code = (
        "from crane_dynamics.gait import TimedGait, timed_gait_start\n"
        "from crane_dynamics.model import default_crane\n"
        "from crane_dynamics.simulator import HybridSimulator, SimConfig\n"
        "from crane_dynamics.terrain import flat\n"
        "sim = HybridSimulator(default_crane(), flat(), SimConfig(max_time_s=0.3))\n"
        "assert sim._compiled_ticks(TimedGait()) is not None\n"
        "print(repr(float(sim.run(TimedGait(), timed_gait_start(sim)).qp[-1, 0])))\n"
    )
    env = {**__import__("os").environ, "CRANE_CACHE_DIR": str(tmp_path / "cache")}

    def start():
        return subprocess.Popen(
            [sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )

    procs = [start() for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert len({o[0] for o in outs}) == 1
    assert any("compiling the fast backend" in o[1] for o in outs)
    third = start()
    out, err = third.communicate(timeout=120)
    assert third.returncode == 0 and out == outs[0][0], (out, err)
    assert "compiling" not in err  # loaded from the cache
