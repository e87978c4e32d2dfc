"""The generated C dynamics against Pinocchio: ABA, ground force, RNEA, gravity, frames and RK4."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from crane_dynamics.contact import stance_force
from crane_dynamics.exceptions import ModelError
from crane_dynamics.fast import build
from crane_dynamics.fast.build import FastBackendError, load_library
from crane_dynamics.fast.codegen import GENERATED_FILE, generate_source, planar_chain
from crane_dynamics.fast.kernel import FastDynamics
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import flat

TOL = 1e-12


@pytest.fixture(scope="module")
def fast(crane):
    return FastDynamics(crane)


def _states(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 5), rng.uniform(-8, 8, 5), rng.uniform(-40, 40, 5)


def _close(got: np.ndarray, ref: np.ndarray) -> None:
    """Equal to 1e-12 relative to the quantity's scale (at least 1)."""
    scale = max(1.0, float(np.max(np.abs(ref))))
    assert np.max(np.abs(got - ref)) <= TOL * scale, (got, ref)


def test_aba_and_ground_force_match_pinocchio(crane, fast):
    data = crane.pinned.createData()
    for q, v, tau in _states(300):
        a, force = fast.aba(q, v, tau)
        _close(a, pin.aba(crane.pinned, data, q, v, tau))
        _close(force, stance_force(crane.pinned, data, q, v, tau, crane.params.total_mass_kg))


def test_rnea_gravity_and_frames_match_pinocchio(crane, fast):
    model, data = crane.pinned, crane.pinned.createData()
    for q, v, a in _states(300, seed=1):
        _close(fast.rnea(q, v, a), pin.rnea(model, data, q, v, a))
        _close(fast.gravity(q), pin.computeGeneralizedGravity(model, data, q))
        pin.framesForwardKinematics(model, data, q)
        for name, xz in fast.frames(q).items():
            _close(xz, data.oMf[model.getFrameId(name)].translation[[0, 2]])


@pytest.mark.parametrize("integrator", ["rk4", "semi-implicit-euler"])
def test_compiled_integrator_matches_the_reference(crane, fast, integrator):
    sim = HybridSimulator(crane, flat(), SimConfig(integrator=integrator, substeps=2, backend="reference"))
    code = 0 if integrator == "rk4" else 1
    for q, v, tau in _states(50, seed=2):
        q_ref, v_ref = sim.integrate(q, v, tau, 1e-3)
        q_got, v_got = fast.integrate(q, v, tau, 0.5e-3, 2, code)
        _close(q_got, q_ref)
        _close(v_got, v_ref)


def test_committed_generated_file_is_current(crane):
    """``python -m crane_dynamics.fast.codegen`` rewrites it; CI fails here when it is stale."""
    assert GENERATED_FILE.read_text() == generate_source(crane.pinned), (
        "crane_dynamics/fast/pinned_dynamics.c is out of date: run python -m crane_dynamics.fast.codegen"
    )


def test_generator_refuses_a_non_planar_chain():
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "tilt")
    model.appendBodyToJoint(joint, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    with pytest.raises(ModelError, match="RY joints"):
        planar_chain(model)


def test_a_generated_model_change_changes_the_dynamics(crane):
    """The numbers are folded in from the model: a heavier torso gives another library, whose ABA is
    the heavier model's (``pin.aba`` on it), not the shipped one's."""
    import ctypes

    model = crane.pinned.copy()
    inertia = model.inertias[3]
    model.inertias[3] = pin.Inertia(inertia.mass * 1.5, inertia.lever, inertia.inertia)
    source = generate_source(model)
    assert source != generate_source(crane.pinned)
    lib = load_library(source)
    assert lib is not load_library(generate_source(crane.pinned))
    pointer = ctypes.POINTER(ctypes.c_double)
    data, shipped = model.createData(), crane.pinned.createData()
    for q, v, tau in _states(20, seed=5):
        a, f = np.empty(5), np.empty(2)
        lib.crane_aba_force(*(x.ctypes.data_as(pointer) for x in (q, v, tau, a, f)))
        _close(a, pin.aba(model, data, q, v, tau))
        assert np.max(np.abs(a - pin.aba(crane.pinned, shipped, q, v, tau))) > 1e-3


def test_missing_compiler_is_a_clear_error(monkeypatch, tmp_path, crane):
    monkeypatch.setenv("CC", "no-such-cc-for-crane")
    monkeypatch.setattr(build, "_loaded", {})
    with pytest.raises(FastBackendError, match="needs a C compiler.*backend='reference'"):
        load_library(generate_source(crane.pinned))


def test_compile_error_names_the_compiler_output(monkeypatch, tmp_path):
    monkeypatch.setenv("CRANE_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(build, "_loaded", {})
    with pytest.raises(FastBackendError, match="compiling the fast backend failed"):
        load_library("this is not C;")
    assert not list(tmp_path.glob("*.so"))  # nothing half-built is left to load


def test_mujoco_model_is_the_same_chain(crane):
    """sim-bench's MuJoCo anchor runs the same dynamics: mass matrix and accelerations equal Pinocchio's."""
    mujoco = pytest.importorskip("mujoco")
    from crane_dynamics.fast.mujoco_model import mjcf

    model = mujoco.MjModel.from_xml_string(mjcf(crane.pinned))
    data = mujoco.MjData(model)
    pdata = crane.pinned.createData()
    for q, v, tau in _states(50, seed=3):
        data.qpos[:], data.qvel[:] = q, v
        data.ctrl[:] = tau[1:]
        mujoco.mj_forward(model, data)
        mass = np.zeros((5, 5))
        for j in range(5):
            column = np.zeros(5)
            mujoco.mj_mulM(model, data, column, np.eye(5)[j])
            mass[:, j] = column
        ref = pin.crba(crane.pinned, pdata, q)
        _close(mass, np.triu(ref) + np.triu(ref, 1).T)
        tau_p = np.concatenate([[0.0], tau[1:]])
        scale = max(1.0, float(np.max(np.abs(pin.aba(crane.pinned, pdata, q, v, tau_p)))))
        assert np.max(np.abs(data.qacc - pin.aba(crane.pinned, pdata, q, v, tau_p))) <= 1e-11 * scale


def test_a_structure_out_of_step_with_its_mirror_is_refused():
    from crane_dynamics.fast.kernel import check_layouts

    class WrongSizes:
        def crane_struct_sizes(self, out, n):
            for i in range(n):
                out[i] = 1
            return n

    class WrongCount:
        def crane_struct_sizes(self, out, n):
            return n + 1

    with pytest.raises(FastBackendError, match="SimParams is 1 bytes in C .* out of step"):
        check_layouts(WrongSizes())
    with pytest.raises(FastBackendError, match="shares .* structures .* out of step"):
        check_layouts(WrongCount())
