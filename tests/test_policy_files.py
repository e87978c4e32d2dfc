"""Policy files that would load and then misbehave are refused at load, naming the file and the problem:
every tensor's shape against the network's declared sizes, finite values, positive scales and limits, the
stored settings inside their ranges. Corrupted copies of the shipped residual policy and offline correctors,
through the Python loaders and ``crane walk --policy``."""

from __future__ import annotations

import copy
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import torch

from crane_rl.learning.checkpoint import CheckpointError
from crane_rl.learning.corrector import load_corrector
from crane_rl.walking.hfcddpg import DATA_DIR, load_quadrant_corrector
from crane_rl.walking.residual import DEFAULT_RESIDUAL_POLICY, load_residual_policy

CORRECTOR = DATA_DIR / "corrector_state1.pt"


def _shipped(path: Path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=True)


def _sd(payload: dict) -> dict:
    return payload["actor_state_dict"]


def _last(payload: dict, part: str) -> str:
    names = sorted(
        {k.rsplit(".", 1)[0] for k in _sd(payload) if k.startswith("mlp.")}, key=lambda n: int(n[4:])
    )
    return f"{names[-1]}.{part}"


def _set(key: str, change: Callable[[torch.Tensor], torch.Tensor]) -> Callable[[dict], None]:
    def edit(payload: dict) -> None:
        name = _last(payload, key.split(":")[1]) if key.startswith("last:") else key
        _sd(payload)[name] = change(_sd(payload)[name].clone())

    return edit


def _nan_weight(payload: dict) -> None:
    _sd(payload)["mlp.2.weight"][3, 5] = math.nan


def _drop(*keys: str) -> Callable[[dict], None]:
    def edit(payload: dict) -> None:
        target = payload
        for key in keys[:-1]:
            target = target[key]
        del target[keys[-1]]

    return edit


def _narrow_hidden(payload: dict) -> None:  # a consistent network, but not of the stated hidden widths
    sd = _sd(payload)
    sd["mlp.2.weight"], sd["mlp.2.bias"] = sd["mlp.2.weight"][:32], sd["mlp.2.bias"][:32]
    sd["mlp.4.weight"] = sd["mlp.4.weight"][:, :32]


def _extra_tensor(payload: dict) -> None:
    _sd(payload)["mlp.1.running_mean"] = torch.zeros(64)


def _integer_bias(payload: dict) -> None:
    _sd(payload)["mlp.0.bias"] = _sd(payload)["mlp.0.bias"].to(torch.int64)


#: Corruptions of either kind of file: ``(name, edit, words the message must hold)``.
COMMON = [
    ("last bias of 1 element", _set("last:bias", lambda b: b[:1]), "bias has shape (1,), expected (2,)"),
    ("NaN weight", _nan_weight, "NaN"),
    ("hidden layer of the wrong width", _set("mlp.2.weight", lambda w: w[:, :10]), "mlp.2.weight has shape"),
    ("a weight without its bias", _drop("actor_state_dict", "mlp.2.bias"), "mlp.2 has no bias"),
    ("no actor", _drop("actor_state_dict"), "actor_state_dict"),
    ("hidden widths other than stated", _narrow_hidden, "hidden widths [64, 32]"),
    ("a foreign tensor", _extra_tensor, "mlp.1.running_mean"),
    ("an integer tensor", _integer_bias, "floating-point"),
    ("negative network dq_max", _set("dq_max", lambda d: -d), "dq_max"),
    (
        "one output",
        lambda p: (_set("last:weight", lambda w: w[:1])(p), _set("last:bias", lambda b: b[:1])(p)),
        "1 outputs, expected 2",
    ),
]

CORRECTOR_CASES = [
    *COMMON,
    (
        "zero obs_scale",
        _set("obs_scale", lambda s: s * torch.tensor([0.0, 1.0])),
        "obs_scale'] must be positive",
    ),
    ("negative env dq_max", lambda p: p["env_config"].update(dq_max_rad=[-0.05, -0.05]), "dq_max_rad"),
    ("no env_config", _drop("env_config"), "env_config"),
    ("an unknown training state", lambda p: p.update(state=7), "state must be 1, 2, 3 or 4"),
    ("three inputs", _set("mlp.0.weight", lambda w: torch.cat([w, w[:, :1]], 1)), "expected (outputs, 2)"),
]

RESIDUAL_CASES = [
    *COMMON,
    ("zero obs_scale", lambda p: p["residual_config"]["obs_scale"].__setitem__(0, 0.0), "obs_scale"),
    ("network obs_scale not ones", _set("obs_scale", lambda s: s * 2), "obs_scale must be ones"),
    (
        "negative dq_max in both places",
        lambda p: (p["residual_config"].update(dq_max_rad=[-0.05, -0.05]), _set("dq_max", lambda d: -d)(p)),
        "dq_max_rad must be 2 numbers each in (0, 0.5]",
    ),
    (
        "zero decision period",
        lambda p: p["residual_config"].update(decision_period_ticks=0),
        "decision_period",
    ),
    ("no residual_config", _drop("residual_config"), "residual_config"),
    ("a negative decision count", lambda p: p.update(decisions=-5), "decisions must be an integer >= 0"),
]


def _write(tmp_path: Path, source: Path, edit: Callable[[dict], None]) -> Path:
    payload = copy.deepcopy(_shipped(source))
    edit(payload)
    path = tmp_path / "bad policy.pt"
    torch.save(payload, path)
    return path


def _refused(load: Callable[[Path], object], path: Path, words: str) -> str:
    with pytest.raises(CheckpointError) as caught:
        load(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: "), message
    assert words in message, message
    assert "\n" not in message
    return message


def test_the_shipped_files_pass_the_checks() -> None:
    load_residual_policy()
    load_quadrant_corrector()


@pytest.mark.parametrize("name, edit, words", CORRECTOR_CASES, ids=[c[0] for c in CORRECTOR_CASES])
def test_a_corrupted_corrector_is_refused_naming_the_file(tmp_path, name, edit, words) -> None:
    path = _write(tmp_path, CORRECTOR, edit)
    _refused(load_corrector, path, words)
    _refused(load_quadrant_corrector, path, words)


@pytest.mark.parametrize("name, edit, words", RESIDUAL_CASES, ids=[c[0] for c in RESIDUAL_CASES])
def test_a_corrupted_residual_policy_is_refused_naming_the_file(tmp_path, name, edit, words) -> None:
    _refused(load_residual_policy, _write(tmp_path, DEFAULT_RESIDUAL_POLICY, edit), words)


@pytest.mark.parametrize("source", [CORRECTOR, DEFAULT_RESIDUAL_POLICY], ids=["corrector", "residual"])
def test_a_truncated_or_foreign_file_is_refused_naming_the_file(tmp_path, source) -> None:
    load = load_corrector if source == CORRECTOR else load_residual_policy
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(source.read_bytes()[:1000])
    _refused(load, truncated, "not a readable")
    text = tmp_path / "notes.pt"
    text.write_text("not a policy\n")
    _refused(load, text, "not a readable")
    other_dict = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other_dict)
    _refused(load, other_dict, "no 'format' key")


@pytest.mark.parametrize(
    "controller, source, edit",
    [
        ("hfcddpg-cl", DEFAULT_RESIDUAL_POLICY, _set("last:bias", lambda b: b[:1])),
        ("hfcddpg", CORRECTOR, _set("dq_max", lambda d: -d)),
    ],
    ids=["residual bias", "corrector dq_max"],
)
def test_walk_refuses_a_bad_policy_in_one_line_with_exit_2(tmp_path, controller, source, edit) -> None:
    path = _write(tmp_path, source, edit)
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "crane_rl",
            "walk",
            "--controller",
            controller,
            "--policy",
            str(path),
            "--steps",
            "3",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr[-2000:]
    assert len(lines) == 1 and str(path) in lines[0], done.stderr
