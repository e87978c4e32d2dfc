"""HFCDDPG: the shipped quadrant correctors, the swing-leg reference correction and ``--policy`` handling.

Conventions (see :mod:`crane_rl.walking.hfcddpg`): deviation ``d = q - q_ref`` [rad] of the swing leg's (hip,
knee); the corrector's increment ``Δ`` moves it to ``d + Δ`` in training and the reference to
``q_ref + Δ`` in walking.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crane_dynamics.gait import LEG_JOINTS
from crane_rl.cli import main
from crane_rl.learning.checkpoint import CheckpointError
from crane_rl.learning.corrector import Corrector
from crane_rl.learning.deviation_env import QUADRANT_SIGNS
from crane_rl.walking.hfcddpg import (
    DATA_DIR,
    QuadrantCorrector,
    SwingLegCorrection,
    load_quadrant_corrector,
    quadrant_of,
    swing_leg_deviations,
)
from crane_rl.walking.walks import WalkSpec, run_walk

LIMIT_TOL_RAD = 1e-12


@pytest.fixture(scope="module")
def quadrant_corrector() -> QuadrantCorrector:
    return load_quadrant_corrector()


# -- (a) loading and quadrant selection -------------------------------------------------------------------


def test_shipped_correctors_load(quadrant_corrector: QuadrantCorrector) -> None:
    assert sorted(quadrant_corrector.correctors) == [1, 2, 3, 4]
    for state, corrector in quadrant_corrector.correctors.items():
        assert isinstance(corrector, Corrector)
        assert (DATA_DIR / f"corrector_state{state}.pt").is_file()
        assert corrector.metadata["state"] == state
        assert corrector.dq_max.shape == (2,) and np.all(corrector.dq_max > 0)
        assert np.all(corrector.low < 0) and np.all(corrector.high > 0)


@pytest.mark.parametrize("state", sorted(QUADRANT_SIGNS))
def test_quadrant_of_matches_training_signs(state: int) -> None:
    signs = np.array(QUADRANT_SIGNS[state])
    for magnitude in ([0.1, 0.2], [1e-6, 3.0], [0.5, 1e-9]):
        assert quadrant_of(signs * np.array(magnitude)) == state


def test_quadrant_of_counts_zero_as_positive() -> None:
    assert quadrant_of(np.zeros(2)) == 1
    assert quadrant_of(np.array([0.0, -0.1])) == 4
    assert quadrant_of(np.array([-0.1, 0.0])) == 2


def test_quadrant_corrector_dispatches_on_quadrant() -> None:
    calls: list[int] = []

    def tagged(state: int):
        def corrector(deviation, low, high):
            calls.append(state)
            return np.zeros(2)

        return corrector

    qc = QuadrantCorrector({s: tagged(s) for s in QUADRANT_SIGNS})
    for state, signs in QUADRANT_SIGNS.items():
        qc(0.05 * np.array(signs), -np.ones(2), np.ones(2))
        assert calls[-1] == state
    with pytest.raises(ValueError, match="missing"):
        QuadrantCorrector({1: tagged(1)})


# -- (b) the correction: stance untouched, |Δ| <= Δq_max, inside the joint limits ---------------------------


@settings(max_examples=200, deadline=None)
@given(
    fractions=st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4),
    deviation=st.lists(st.floats(-0.5, 0.5), min_size=4, max_size=4),
    stance=st.sampled_from([0, 1]),
)
def test_correction_respects_stance_step_bound_and_limits(
    quadrant_corrector: QuadrantCorrector,
    limits: tuple[np.ndarray, np.ndarray],
    fractions: list[float],
    deviation: list[float],
    stance: int,
) -> None:
    lower, upper = limits
    q_ref = lower + np.array(fractions) * (upper - lower)
    q = q_ref + np.array(deviation)
    correction = SwingLegCorrection(quadrant_corrector, lower, upper)
    out = correction(q_ref.copy(), q.copy(), stance)
    stance_idx, swing_idx = list(LEG_JOINTS[stance]), list(LEG_JOINTS[1 - stance])
    assert out.shape == (4,)
    np.testing.assert_array_equal(out[stance_idx], q_ref[stance_idx])
    dq_max = quadrant_corrector.correctors[quadrant_of(q[swing_idx] - q_ref[swing_idx])].dq_max
    step = out[swing_idx] - q_ref[swing_idx]
    assert np.all(np.abs(step) <= dq_max + LIMIT_TOL_RAD)
    np.testing.assert_allclose(correction.last_increment_rad, step, rtol=0, atol=1e-15)
    assert np.all(out[swing_idx] >= lower[swing_idx] - LIMIT_TOL_RAD)
    assert np.all(out[swing_idx] <= upper[swing_idx] + LIMIT_TOL_RAD)


@pytest.mark.parametrize("stance", [0, 1])
def test_correction_at_a_joint_limit_stays_inside(
    quadrant_corrector: QuadrantCorrector, limits: tuple[np.ndarray, np.ndarray], stance: int
) -> None:
    """References on the limits with deviations pushing the increment outward: clipped to the limit."""
    lower, upper = limits
    swing = list(LEG_JOINTS[1 - stance])
    correction = SwingLegCorrection(quadrant_corrector, lower, upper)
    for q_ref, dev in ((upper, -0.1), (lower, +0.1)):  # lagging at the upper / leading at the lower limit
        q = q_ref.copy()
        q[swing] += dev
        out = correction(q_ref.copy(), q, stance)
        assert np.all(out[swing] >= lower[swing] - LIMIT_TOL_RAD)
        assert np.all(out[swing] <= upper[swing] + LIMIT_TOL_RAD)


# -- (c) sign: the trained correctors reduce the deviation ------------------------------------------------


@pytest.mark.parametrize("stance", [0, 1])
@pytest.mark.parametrize("knee_dev", [-0.05, 0.0, 0.05])
def test_lagging_swing_hip_reference_moves_ahead(
    quadrant_corrector: QuadrantCorrector,
    limits: tuple[np.ndarray, np.ndarray],
    stance: int,
    knee_dev: float,
) -> None:
    lower, upper = limits
    q_ref = np.array([-0.4, 0.5, -0.3, 0.6])
    hip, knee = LEG_JOINTS[1 - stance]
    q = q_ref.copy()
    q[hip] -= 0.05  # q - q_ref = -0.05 rad: lagging
    q[knee] += knee_dev
    out = SwingLegCorrection(quadrant_corrector, lower, upper)(q_ref, q, stance)
    assert out[hip] - q_ref[hip] > 0.0


@pytest.mark.parametrize("state", sorted(QUADRANT_SIGNS))
def test_corrector_reduces_deviation_in_training_box(
    quadrant_corrector: QuadrantCorrector, state: int
) -> None:
    """On a grid of the quadrant's part of the training box: ``|d + Δ| < |d|`` (Euclidean), and per joint
    wherever that joint's deviation is not small (>= 0.03 rad)."""
    corrector = quadrant_corrector.correctors[state]
    signs = np.array(QUADRANT_SIGNS[state])
    hip = np.linspace(0.005, corrector.high[0], 12)
    knee = np.linspace(0.005, corrector.high[1], 12)
    d = signs * np.stack(np.meshgrid(hip, knee), axis=-1).reshape(-1, 2)
    new = d + np.array([quadrant_corrector(x, corrector.low, corrector.high) for x in d])
    assert np.all(np.linalg.norm(new, axis=1) < np.linalg.norm(d, axis=1))
    large = np.abs(d) >= 0.03
    assert np.all(np.abs(new)[large] < np.abs(d)[large])


# -- (d) --policy -----------------------------------------------------------------------------------------


def test_single_policy_file_serves_every_quadrant(tmp_path: Path) -> None:
    policy = tmp_path / "policy.pt"
    shutil.copyfile(DATA_DIR / "corrector_state3.pt", policy)
    qc = load_quadrant_corrector(policy)
    assert sorted(qc.correctors) == [1, 2, 3, 4]
    assert len({id(c) for c in qc.correctors.values()}) == 1
    assert qc.correctors[1].metadata["state"] == 3


def test_state_folder_layout_loads(tmp_path: Path) -> None:
    for state in QUADRANT_SIGNS:
        (tmp_path / f"state{state}").mkdir()
        shutil.copyfile(DATA_DIR / f"corrector_state{state}.pt", tmp_path / f"state{state}" / "policy.pt")
    qc = load_quadrant_corrector(tmp_path)
    assert {s: c.metadata["state"] for s, c in qc.correctors.items()} == {1: 1, 2: 2, 3: 3, 4: 4}


def test_folder_without_policies_is_a_checkpoint_error(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match=str(tmp_path)) as info:
        load_quadrant_corrector(tmp_path)
    assert "state1" in str(info.value)
    with pytest.raises(CheckpointError, match="no such policy file or folder"):
        load_quadrant_corrector(tmp_path / "missing")


def test_corrupt_policy_is_a_checkpoint_error_naming_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "policy.pt"
    bad.write_bytes(b"\x00not a torch file\xff" * 16)
    with pytest.raises(CheckpointError) as info:
        load_quadrant_corrector(bad)
    assert str(bad) in str(info.value)


def test_cli_corrupt_policy_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "policy.pt"
    bad.write_bytes(b"garbage" * 32)
    argv = [
        "walk",
        "--controller",
        "hfcddpg",
        "--policy",
        str(bad),
        "--steps",
        "3",
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(argv) == 2
    assert str(bad) in capsys.readouterr().err


def test_cli_policy_with_hf_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    policy = tmp_path / "policy.pt"
    shutil.copyfile(DATA_DIR / "corrector_state1.pt", policy)
    argv = [
        "walk",
        "--controller",
        "hf",
        "--policy",
        str(policy),
        "--steps",
        "3",
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(argv) == 2
    assert "hfcddpg" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# -- (e) a short HFCDDPG walk -----------------------------------------------------------------------------


def test_short_hfcddpg_walk_on_stones() -> None:
    spec = WalkSpec(terrain="stones", step_length_m=0.3, steps=8, controller="hfcddpg")
    _, metrics = run_walk(spec)
    assert metrics["success"], metrics["termination"]
    assert not metrics["fell"]
    assert metrics["steps"] == 8
    assert set(metrics["joint_error"]) >= {"q1", "q2", "q3", "q4"}
    assert np.isfinite(metrics["same_deg"]) and metrics["same_deg"] > 0
    assert metrics["spec"]["controller"] == "hfcddpg"


def test_swing_leg_deviations_take_the_swing_leg_and_skip_the_start_up() -> None:
    """On a hand-made log: the left leg swings while the right one stands (stance 1) and vice versa;
    start-up ticks (phase NaN) are left out."""
    q_ref = np.zeros((3, 4))
    q = np.array([[9.0, 9.0, 9.0, 9.0], [0.1, 0.2, 0.3, 0.4], [0.1, 0.2, 0.3, 0.4]])
    log = {"phase": np.array([np.nan, 0.5, 0.5]), "stance": np.array([0, 1, 0]), "q": q, "q_ref": q_ref}
    d = swing_leg_deviations(log)
    np.testing.assert_array_equal(d, [[0.1, 0.2], [0.3, 0.4]])  # q1, q2 swing; then q3, q4
    assert LEG_JOINTS[0] == (0, 1) and LEG_JOINTS[1] == (2, 3)


def test_shipped_correctors_were_trained_on_the_measured_deviation_range(
    quadrant_corrector: QuadrantCorrector,
) -> None:
    """Their |e_max| (0.045, 0.123 rad) is the largest HF swing-leg deviation of the walks they were
    trained for — the walker of that time (0.7 m/s), on the cell that sets both, stairs 0.03 m, under the
    paper's pinned contact model; the default walker (0.6 m/s) deviates less there, inside the range they
    were trained on. (Correctors retrained at its own deviations walked fewer of the tables' cells: the
    shipped ones were kept.)"""
    from crane_rl.walking.walks import simulate_walk

    trained = {tuple(c.metadata["env_config"]["e_max_rad"]) for c in quadrant_corrector.correctors.values()}
    assert len(trained) == 1
    (e_max,) = trained
    from crane_rl.walking.walker_config import default_walker_config

    def measured(speed_mps: float) -> np.ndarray:
        walker = default_walker_config({"control.controller": "hf", "speed.desired_mps": speed_mps})
        spec = WalkSpec(
            terrain="stairs", height_m=0.03, steps=20, controller="hf", contact_model="pinned", walker=walker
        )
        return np.abs(swing_leg_deviations(simulate_walk(spec).controller.reference_log())).max(axis=0)

    np.testing.assert_allclose(e_max, measured(0.7), atol=5e-4)  # the 3-decimal figures they were trained on
    assert default_walker_config().speed.desired_mps == 0.6
    assert np.all(measured(0.6) <= np.asarray(e_max)), measured(0.6)
