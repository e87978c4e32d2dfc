"""The timed gait's fast path from one source: the kernels of :mod:`crane_dynamics.kernels` compiled by numba
are bit for bit the same functions run as plain Python (what the reference classes call), the generated
Python dynamics compiled are bit for bit the generated Python uncompiled and Pinocchio's to 1e-12, and the
compiled code is cached by the hash of every
source it depends on (an edit to a function another one calls recompiles both)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from crane_dynamics.controllers.hf import HFController
from crane_dynamics.coordinates import JOINT_FROM_PINNED_TORQUE, RELABEL_INV
from crane_dynamics.fast import jit
from crane_dynamics.fast import pinned_dynamics as generated
from crane_dynamics.fast.codegen import GENERATED_PY_FILE, generate_python_source
from crane_dynamics.fast.timed import joint_ctrl_record, timed_gait_record
from crane_dynamics.gait import TimedGait, gravity_compensation, timed_gait_start
from crane_dynamics.model import default_crane
from crane_dynamics.simulator import HybridSimulator, HybridState, SimConfig
from crane_dynamics.terrain import flat, make_terrain


@pytest.fixture(scope="module")
def crane():
    return default_crane()


@pytest.fixture(scope="module")
def k():
    """The kernels compiled (loaded from the cache after the first run)."""
    return jit.kernels()


@pytest.fixture(scope="module")
def py():
    """The same kernel copies, uncompiled: plain Python calling plain Python."""
    return jit.kernels(compiled=False)


def _states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 5), rng.uniform(-8, 8, 5), rng.uniform(-40, 40, 5)


def _same(a, b) -> bool:
    """Bit for bit (NaN equal to NaN)."""
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


# -- the generated dynamics ---------------------------------------------------------------------------
def test_the_generated_dynamics_compiled_equal_uncompiled_and_pinocchio(crane, k):
    """The generated Python dynamics numba-compiled give the uncompiled Python's numbers to the last bit,
    and Pinocchio's to 1e-12 (relative to the quantity's scale): ABA, RNEA, gravity and the frames."""
    model, data = crane.pinned, crane.pinned.createData()
    frame_ids = [model.getFrameId(name) for name in k.FRAME_NAMES]
    assert tuple(k.FRAME_NAMES) == tuple(generated.FRAME_NAMES) and len(frame_ids) == k.NFRAMES
    sizes = (("a", 5), ("f", 2), ("tau", 5), ("g", 5), ("xz", 2 * k.NFRAMES))
    plain = {name: np.empty(n) for name, n in sizes}
    fast = {name: np.empty(n) for name, n in sizes}

    def close(got, want) -> bool:
        return float(np.max(np.abs(got - want))) <= 1e-12 * max(1.0, float(np.max(np.abs(want))))

    for q, v, tau in _states(200, seed=11):
        generated.aba(q, v, tau, plain["a"], plain["f"])
        k.aba(q, v, tau, fast["a"], fast["f"])
        assert _same(fast["a"], plain["a"]) and _same(fast["f"], plain["f"])
        assert close(fast["a"], pin.aba(model, data, q, v, tau))
        generated.rnea(q, v, fast["a"], plain["tau"])
        k.rnea(q, v, fast["a"], fast["tau"])
        assert _same(fast["tau"], plain["tau"])
        assert close(fast["tau"], pin.rnea(model, data, q, v, fast["a"]))
        assert close(fast["tau"], tau)  # RNEA of ABA's accelerations: the torque back
        generated.gravity(q, plain["g"])
        k.gravity(q, fast["g"])
        assert _same(fast["g"], plain["g"])
        assert close(fast["g"], pin.computeGeneralizedGravity(model, data, q))
        generated.frames(q, plain["xz"])
        k.frames(q, fast["xz"])
        assert _same(fast["xz"], plain["xz"])
        pin.framesForwardKinematics(model, data, q)
        want = np.concatenate([data.oMf[i].translation[[0, 2]] for i in frame_ids])
        assert close(fast["xz"], want)


def test_another_model_gets_its_own_generated_python(crane):
    """A heavier torso: its generated Python (written into the cache, imported from there) is that model's
    dynamics, and the kernels bound to it use it."""
    model = crane.pinned.copy()
    inertia = model.inertias[3]
    model.inertias[3] = pin.Inertia(inertia.mass * 1.5, inertia.lever, inertia.inertia)
    source = generate_python_source(model)
    assert source != generate_python_source(crane.pinned)
    heavy = jit.kernels(source, compiled=False)
    assert heavy.folder != jit.kernel_folder(generate_python_source(crane.pinned))
    data, a, f = model.createData(), np.empty(5), np.empty(2)
    for q, v, tau in _states(10, seed=12):
        heavy.aba(q, v, tau, a, f)
        scale = max(1.0, float(np.max(np.abs(a))))
        assert np.max(np.abs(a - pin.aba(model, data, q, v, tau))) <= 1e-12 * scale
    # The integrator the kernels compile calls the heavy model's dynamics, not the shipped ones.
    q, v, tau = next(_states(1, seed=13))
    qs, vs = [], []
    for ns in (heavy, jit.kernels(compiled=False)):
        qq, vv = q.copy(), v.copy()
        ns.integrate(qq, vv, tau, 1e-3, 1, 0, np.zeros(5), False, np.zeros((ns.SCRATCH_ROWS, 5)))
        qs.append(qq)
        vs.append(vv)
    assert np.max(np.abs(vs[0] - vs[1])) > 1e-6


# -- compiled = uncompiled, and = the reference classes --------------------------------------------------
def _joint_inputs(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for i in range(n):
        scale = (0.02, 0.2, 2.0)[i % 3]  # inside the fuzzy band, at its edge, far outside it
        yield tuple(rng.normal(size=4) * s for s in (scale, 10 * scale, scale, 10 * scale))


def test_joint_controllers_compiled_uncompiled_and_classes_agree_bit_for_bit(k, py):
    pd = TimedGait().joint_controller
    hf = HFController()
    hf_rec = joint_ctrl_record(hf)[0]
    table = hf.kernel_table()
    hf_args = [
        np.asarray(table[name], dtype=float) for name in ("scale_e", "scale_de", "slope_e", "slope_de")
    ]
    hf_args += [np.asarray(table["limit_nm"], dtype=float), np.asarray(table["coef"], dtype=float)]
    for q, v, q_ref, v_ref in _joint_inputs(300, seed=21):
        outs = []
        for ns in (k, py):
            tau = np.empty(4)
            ns.pd_torque(pd.kp, pd.kd, pd.torque_limits_nm, q, v, q_ref, v_ref, tau)
            outs.append(tau)
        assert _same(outs[0], outs[1]) and _same(outs[0], pd.torque(q, v, q_ref, v_ref))
        outs = []
        for ns in (k, py):
            tau, tau_rec = np.empty(4), np.empty(4)
            assert ns.hf_torque(*hf_args, q, v, q_ref, v_ref, tau) == 0
            assert ns.joint_torque(hf_rec, q, v, q_ref, v_ref, tau_rec) == 0
            assert _same(tau, tau_rec)
            outs.append(tau)
        assert _same(outs[0], outs[1]) and _same(outs[0], hf.torque(q, v, q_ref, v_ref))
    bad = np.array([0.0, 0.0, np.nan, 0.0])
    for ns in (k, py):
        assert ns.hf_torque(*hf_args, bad, bad * 0, bad * 0, bad * 0, np.empty(4)) == 3  # the third joint


def test_timed_gait_pieces_compiled_uncompiled_and_classes_agree_bit_for_bit(crane, k, py):
    sim = HybridSimulator(crane, flat(), SimConfig(backend="reference"))
    gait = TimedGait()
    record = timed_gait_record(gait, sim)[0]
    rng = np.random.default_rng(31)
    start = timed_gait_start(sim)
    gait.reset(start, sim)
    for s in [0.0, 1e-17, 0.25, 0.5, 1 - 1e-16, 1.0, 1.3, *rng.uniform(0, 1, 50)]:
        assert k.minimum_jerk(s) == py.minimum_jerk(s)
    for i in range(200):
        qp, vp = start.qp + rng.normal(size=5) * 0.2, rng.normal(size=5)
        stance = i % 2
        state = HybridState(qp, vp, stance, np.zeros(2), t_s=rng.uniform(0, 0.5), step_start_s=0.0)
        if i % 7 == 0:
            gait.on_touchdown(state, sim)  # a new step: the swing references start here
        joints, rates = RELABEL_INV[stance] @ qp, RELABEL_INV[stance] @ vp
        legs = (sim.shank_length_m, sim.thigh_length_m)
        hip_vx = [ns.hip_velocity_x(*legs, qp, vp) for ns in (k, py)]
        assert hip_vx[0] == hip_vx[1] == sim.hip_velocity_x(state)
        refs = []
        for ns in (k, py):
            q_ref, v_ref = np.empty(4), np.empty(4)
            args = (stance, state.time_in_step_s, gait._swing_thigh_start, gait._swing_knee_start)
            ns.timed_reference(record, *args, joints, rates, hip_vx[0], q_ref, v_ref)
            refs.append((q_ref, v_ref))
        assert _same(refs[0][0], refs[1][0]) and _same(refs[0][1], refs[1][1])
        q_ref, v_ref = gait.reference(state, sim)  # the class: the same kernel, as plain Python
        assert _same(refs[0][0], q_ref) and _same(refs[0][1], v_ref)
        grav = pin.computeGeneralizedGravity(sim.pinned, sim.pinned_data, qp)
        outs = []
        for ns in (k, py):
            tau = np.zeros(4)
            ns.add_gravity_compensation(grav, JOINT_FROM_PINNED_TORQUE[stance], tau)
            outs.append(tau)
        assert _same(outs[0], outs[1]) and _same(outs[0], gravity_compensation(state, sim))


def test_the_integrator_and_touchdown_search_compiled_equal_uncompiled(crane, k, py):
    sim = HybridSimulator(crane, flat(), SimConfig(backend="reference"))
    from crane_dynamics.fast.timed import sim_record

    params = sim_record(sim, k.FRAME_NAMES)
    breaks, heights = (
        np.array(sim.terrain.breaks_m, dtype=float),
        np.array(sim.terrain.heights_m, dtype=float),
    )
    for q, v, tau in _states(5, seed=41):
        v, tau = v * 0.1, tau * 0.2
        a0 = np.empty(5)
        k.aba(q, v, tau, a0, np.empty(2))
        for integrator in (0, 1):
            outs = []
            for ns in (k, py):
                qq, vv = q.copy(), v.copy()
                ns.integrate(qq, vv, tau, 5e-4, 2, integrator, a0, True, np.zeros((ns.SCRATCH_ROWS, 5)))
                outs.append((qq, vv))
            assert _same(outs[0][0], outs[1][0]) and _same(outs[0][1], outs[1][1])
            name = ("rk4", "semi-implicit-euler")[integrator]
            ref = HybridSimulator(crane, flat(), SimConfig(backend="reference", integrator=name, substeps=2))
            for got, want in zip(outs[0], ref.integrate(q, v, tau, 1e-3), strict=True):
                np.testing.assert_allclose(
                    got, want, rtol=0, atol=1e-12 * max(1.0, float(np.max(np.abs(want))))
                )
        outs = []
        for ns in (k, py):
            qo, vo = np.empty(5), np.empty(5)
            w, xz = np.zeros((ns.SCRATCH_ROWS, 5)), np.zeros(2 * ns.NFRAMES)
            h = ns.locate_touchdown(params, breaks, heights, q, v, tau, a0, 0.0, 0.0, qo, vo, w, xz)
            outs.append((h, qo, vo))
        assert outs[0][0] == outs[1][0] and _same(outs[0][1], outs[1][1]) and _same(outs[0][2], outs[1][2])


def _mid_step_ticks(crane, gait, ns, n: int):
    """Up to ``n`` ticks of the timed gait's loop on the kernels ``ns``, from 0.1 s into a reference walk."""
    sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=5.0, backend="reference"))
    rollout = sim.start(gait, timed_gait_start(sim))
    rollout.advance(0.1)
    ticks = gait.compiled(sim).ticks(sim, chunk=n)
    ticks.k = ns
    state = rollout.state.copy()
    return ticks.run(state, rollout._armed, n), ticks


@pytest.mark.parametrize("controller", ["pd", "hf"])
def test_the_tick_loop_compiled_equals_uncompiled_bit_for_bit(crane, k, py, controller):
    """The whole quiet-tick loop (controller, limits, RK4 on the generated ABA, guards) compiled and as
    plain Python, from the same state: the same ticks committed, the same records to the last bit."""

    def gait():
        return TimedGait(joint_controller=HFController()) if controller == "hf" else TimedGait()

    n_c, compiled = _mid_step_ticks(crane, gait(), k, 60)
    n_p, plain = _mid_step_ticks(crane, gait(), py, 60)
    assert n_c == n_p > 30
    for name in ("t", "qp", "vp", "tau", "force"):
        assert _same(getattr(compiled, name)[:n_c], getattr(plain, name)[:n_p]), name
    assert compiled.stop == plain.stop and compiled.armed == plain.armed


_DISABLED_JIT_WALK = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from crane_dynamics.gait import TimedGait, timed_gait_start
    from crane_dynamics.model import default_crane
    from crane_dynamics.simulator import HybridSimulator, SimConfig
    from crane_dynamics.terrain import flat

    sim = HybridSimulator(default_crane(), flat(), SimConfig(max_time_s=0.25, backend="fast"))
    rollout = sim.start(TimedGait(), timed_gait_start(sim))
    rollout.advance()
    result = rollout.finish()
    np.savez(sys.argv[1], t=result.t, qp=result.qp, vp=result.vp, tau=result.tau, grf=result.grf)
    plain = type(rollout._compiled.k.timed_ticks).__name__ == "function"
    print(json.dumps({"compiled": rollout._compiled is not None, "plain": plain}))
    """
)


def test_a_walk_with_numba_disabled_is_the_compiled_walk_bit_for_bit(crane, tmp_path):
    """``NUMBA_DISABLE_JIT=1``: numba hands the kernels back as Python, and the fast backend's walk (its
    quiet ticks run by that Python) is the compiled walk to the last bit."""
    out = tmp_path / "plain.npz"
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "CRANE_CACHE_DIR": str(tmp_path / "cache")}
    proc = subprocess.run(
        [sys.executable, "-c", _DISABLED_JIT_WALK, str(out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.splitlines()[-1])
    assert report == {"compiled": True, "plain": True}
    assert "compiling the fast backend" not in proc.stderr  # nothing was compiled
    sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=0.25, backend="fast"))
    fast = sim.run(TimedGait(), timed_gait_start(sim))
    with np.load(out) as plain:
        for name in plain.files:
            assert _same(plain[name], getattr(fast, name)), name


def test_entry_points_compile_once_for_every_walk(crane, k):
    """Records in one-element arrays and fresh writeable terrain tables: PD and HF, flat and stairs, the
    batch and the touchdown search each have one compiled signature (a read-only array or a record scalar
    would add another compile)."""
    from crane_dynamics.fast.timed import BatchedTicks

    stairs = make_terrain("stairs", height_m=0.02, steps_up=2, landing_treads=1, steps_down=2)
    for terrain in (flat(), stairs):
        for controller in (None, HFController()):
            sim = HybridSimulator(crane, terrain, SimConfig(max_time_s=1.0))
            gait = TimedGait() if controller is None else TimedGait(joint_controller=controller)
            result = sim.run(gait, timed_gait_start(sim), n_steps=2)
            assert result.steps >= 1
            start = timed_gait_start(sim)
            gait.reset(start, sim)
            BatchedTicks(sim, gait.compiled(sim), start, 3).step()
    for name in ("timed_ticks", "timed_ticks_batch", "locate_touchdown"):
        assert len(getattr(k, name).signatures) == 1, (name, getattr(k, name).signatures)


# -- the cache --------------------------------------------------------------------------------------------
def test_the_cache_key_covers_every_source(monkeypatch):
    source = GENERATED_PY_FILE.read_text()
    key = jit.source_key(source)
    assert jit.kernel_folder(source).name == f"numba_{key}"
    assert jit.source_key(source + "\n") != key  # the dynamics
    original = jit._module_source
    for module in (*jit.KERNEL_MODULES, *jit.OTHER_SOURCES):
        monkeypatch.setattr(
            jit, "_module_source", lambda name, m=module: original(name) + ("#" if name == m else "")
        )
        assert jit.source_key(source) != key, module
    monkeypatch.setattr(jit, "_module_source", original)
    monkeypatch.setattr(jit, "_numba_version", lambda: "0.0.0")
    assert jit.source_key(source) != key


_TWO_MODULES = {
    "kerntest/__init__.py": "",
    "kerntest/inner.py": "def twice(x):\n    return {factor} * x\n",
    "kerntest/outer.py": "from kerntest.inner import twice\n\n\ndef call(x):\n    return twice(x) + 1.0\n",
}
_CALL = textwrap.dedent(
    """
    import importlib, sys
    sys.path.insert(0, sys.argv[1])
    from crane_dynamics.fast.jit import compile_modules
    modules = [importlib.import_module("kerntest.inner"), importlib.import_module("kerntest.outer")]
    ns = compile_modules(modules, warm_up=lambda ns: ns.call(1.0))
    print(ns.call(1.0), ns.folder.name)
    """
)


def _write_modules(root: Path, factor: str) -> None:
    for name, text in _TWO_MODULES.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text.format(factor=factor))


def test_an_edit_to_a_called_function_in_another_module_recompiles(tmp_path):
    """numba's own cache checks a function's bytecode and file, not those of what it calls: ``call``'s
    cached code would keep the old ``twice``. Named by the hash of every module's source, the cache folder
    changes with the edit, so the next process compiles afresh, and says so once; an unchanged source
    loads silently."""
    env = {**os.environ, "CRANE_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("NUMBA_DISABLE_JIT", None)
    src = tmp_path / "src"

    def child() -> tuple[float, str, str]:
        proc = subprocess.run(
            [sys.executable, "-c", _CALL, str(src)], env=env, capture_output=True, text=True, timeout=300
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        value, folder = proc.stdout.split()
        return float(value), folder, proc.stderr

    _write_modules(src, "2.0")
    value, first, err = child()
    assert value == 3.0
    assert err.count("compiling the fast backend (numba), once: ~") == 1
    assert child()[0] == 3.0 and "compiling" not in child()[2]  # cached: silent
    _write_modules(src, "3.0")  # only the called module changes
    value, second, err = child()
    assert value == 4.0 and second != first
    assert err.count("compiling the fast backend (numba), once: ~") == 1
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == sorted([first, second])


def _timed_walk(crane, backend: str, gait: TimedGait, pause_s: float | None = None, change=None):
    sim = HybridSimulator(crane, flat(), SimConfig(backend=backend, max_time_s=1.5))
    rollout = sim.start(gait, timed_gait_start(sim), None, False)
    if pause_s is not None:
        rollout.advance(until_t_s=pause_s)
        change(gait)
    rollout.advance()
    return rollout.finish()


@pytest.mark.parametrize(
    "case",
    ["hf limits reassigned", "gait setting changed mid-run", "controller gain changed mid-run"],
)
def test_the_fast_timed_walk_runs_the_settings_the_python_runs(crane, case) -> None:
    """What the Python reads (a controller's captured tables, the gait's config every tick) is what the
    compiled ticks run: before, a reassigned HF limit and a setting changed between two advance calls
    were silently ignored by the compiled path (0.53 and 0.59 rad from the reference walk)."""

    def build() -> TimedGait:
        controller = HFController()
        if case == "hf limits reassigned":
            controller.torque_limits_nm = np.full(4, 8.0)  # documented read-only: neither backend uses it
        return TimedGait(joint_controller=controller)

    def change(gait: TimedGait) -> None:
        if case == "gait setting changed mid-run":
            gait.config.target_speed_mps = 0.7
            gait.config.swing_knee_peak_rad = 0.5
        elif case == "controller gain changed mid-run":
            gait.joint_controller = HFController.default_config(kp=np.full(4, 90.0))

    pause = None if case == "hf limits reassigned" else 0.5
    fast = _timed_walk(crane, "fast", build(), pause, change)
    ref = _timed_walk(crane, "reference", build(), pause, change)
    assert fast.qp.shape == ref.qp.shape
    assert np.max(np.abs(fast.qp - ref.qp)) < 1e-9
