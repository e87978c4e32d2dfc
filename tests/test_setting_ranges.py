"""Every numeric setting of every config has a physical range, checked by the config itself (Python and
``--set`` alike): a value just outside is refused with one message naming the dotted path and the range,
and the command line turns it into one line on stderr and exit code 2 before any work starts."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import time

import pytest

from crane_dynamics.config_paths import Range, check_ranges, leaf_fields, range_of, replace_paths
from crane_dynamics.exceptions import CraneError, SettingRangeError
from crane_dynamics.simulator import SimConfig
from crane_rl.closed_loop.residual_training import ResidualTrainConfig
from crane_rl.learning.deviation_env import DeviationEnvConfig
from crane_rl.learning.training import TrainConfig
from crane_rl.walking.residual import ResidualConfig
from crane_rl.walking.walker_config import WalkerConfig

CONFIGS = {
    "SimConfig": SimConfig,
    "WalkerConfig": WalkerConfig,
    "TrainConfig": TrainConfig,
    "ResidualTrainConfig": ResidualTrainConfig,
}
#: A numeric leaf: a number, an optional one, or a tuple of numbers (of fixed or any length).
NUMERIC = re.compile(r"^(tuple\[)?(float|int)(,(float|int))*(,\.\.\.)?\]?(\|None)?$")


def _numeric_leaves() -> list[tuple[str, str, str]]:
    leaves = []
    for name, cls in CONFIGS.items():
        for path, hint in leaf_fields(cls()).items():
            if NUMERIC.match(hint.replace(" ", "")):
                leaves.append((name, path, hint.replace(" ", "")))
    return leaves


NUMERIC_LEAVES = _numeric_leaves()


def test_the_walk_finds_the_numeric_leaves_of_every_config() -> None:
    paths = {f"{name}:{path}" for name, path, _ in NUMERIC_LEAVES}
    for expected in (
        "SimConfig:substeps",
        "WalkerConfig:swing.clearance_m",
        "WalkerConfig:start.kp",
        "WalkerConfig:speed.desired_mps",
        "TrainConfig:frames_per_batch",
        "TrainConfig:env.e_max_rad",
        "TrainConfig:env.deviation_low_rad",
        "TrainConfig:hidden",
        "ResidualTrainConfig:residual.obs_scale",
        "ResidualTrainConfig:num_threads",
    ):
        assert expected in paths
    assert len(NUMERIC_LEAVES) > 100


def _just_outside(rng: Range, integer: bool) -> list[float]:
    """The values nearest to the range on either side that it refuses."""
    if integer:
        return [
            math.floor(rng.lo) - 1 if not rng.lo_open else rng.lo,
            rng.hi + 1 if not rng.hi_open else rng.hi,
        ]
    below = rng.lo if rng.lo_open else rng.lo - max(1e-9, abs(rng.lo) * 1e-9)
    above = rng.hi if rng.hi_open else rng.hi + max(1e-9, abs(rng.hi) * 1e-9)
    return [below, above]


def _inside(rng: Range) -> float:
    return (rng.lo + rng.hi) / 2


@pytest.mark.parametrize(
    "config_name, path, hint", NUMERIC_LEAVES, ids=[f"{c}:{p}" for c, p, _ in NUMERIC_LEAVES]
)
def test_every_numeric_leaf_has_a_range_and_refuses_a_value_just_outside(
    config_name: str, path: str, hint: str
) -> None:
    config = CONFIGS[config_name]()
    rng = range_of(config, path)
    assert rng is not None, f"{config_name}.{path} has no range"
    integer = "int" in hint and "float" not in hint
    current = config
    for name in path.split("."):
        current = getattr(current, name)
    for outside in _just_outside(rng, integer):
        if hint.startswith("tuple["):
            base = list(current) if current is not None else [_inside(rng)] * (hint.count(",") + 1)
            value = tuple([outside, *base[1:]])
        else:
            value = outside
        with pytest.raises(SettingRangeError) as caught:
            replace_paths(config, {path: value})
        message = str(caught.value)
        assert f"{path} must be" in message and rng.interval() in message, message
        assert caught.value.path == path
        assert isinstance(caught.value, CraneError) and isinstance(caught.value, ValueError)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, "1", True, None])
def test_a_range_refuses_what_is_not_a_finite_number(value) -> None:
    with _refused("swing.clearance_m must be a number in [0, 0.3]"):
        WalkerConfig().with_overrides({"swing.clearance_m": value})


def _refused(text: str):
    return pytest.raises(SettingRangeError, match=re.escape(text))


def test_python_users_get_the_same_checks_as_the_command_line() -> None:
    """The configs check themselves: built directly, from a dict, or group by group."""
    with pytest.raises(
        SettingRangeError, match=re.escape("SimConfig: substeps must be an integer in [1, 20]")
    ):
        SimConfig(substeps=100_000_000)
    with pytest.raises(
        SettingRangeError, match=re.escape("frames_per_batch must be an integer in [1, 100000]")
    ):
        TrainConfig(frames_per_batch=1_000_000_000)
    with pytest.raises(SettingRangeError, match="num_threads must be an integer in"):
        TrainConfig(num_threads=0)
    with pytest.raises(SettingRangeError, match="seed must be an integer in"):
        TrainConfig(seed=-1)
    with _refused("TrainConfig: env.max_steps must be"):
        TrainConfig(env={"max_steps": 0})
    with pytest.raises(
        SettingRangeError, match=re.escape("WalkerConfig: swing.xfrac must be a number in (0, 1]")
    ):
        WalkerConfig.from_dict({"swing": {"xfrac": 1.5}})
    with pytest.raises(
        SettingRangeError, match=re.escape("DeviationEnvConfig: dq_max_rad must be 2 numbers")
    ):
        DeviationEnvConfig(dq_max_rad=(0.05,))
    with pytest.raises(SettingRangeError, match="decision_period_ticks must be an integer in"):
        ResidualConfig(decision_period_ticks=2.0)  # type: ignore[arg-type]
    with _refused("residual.max_phase"):
        replace_paths(ResidualTrainConfig(), {"residual.max_phase": math.inf})
    with _refused("hidden must be integers (at most 8)"):
        TrainConfig(hidden=(64,) * 9)


def test_a_fall_check_is_still_turned_off_by_an_infinite_threshold() -> None:
    config = SimConfig(max_pitch_rad=math.inf, min_hip_height_m=-math.inf)
    assert config.max_pitch_rad == math.inf
    with _refused("max_pitch_rad must be a number in (0, 3.14159] or inf (off)"):
        SimConfig(max_pitch_rad=-math.inf)


def test_a_range_names_a_real_field() -> None:
    class Bad(SimConfig):
        RANGES = {"no_such_field": Range(0, 1)}

    with pytest.raises(TypeError, match="no_such_field"):
        Bad()
    check_ranges(SimConfig())


def _crane(*args: str, timeout: float = 120.0) -> tuple[subprocess.CompletedProcess, float]:
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "crane_rl", *args], capture_output=True, text=True, timeout=timeout
    )
    return done, time.perf_counter() - start


@pytest.mark.parametrize(
    "args, named",
    [
        (["train", "--set", "frames_per_batch=1000000000", "--quiet"], "--set frames_per_batch=1000000000"),
        (["walk", "--set", "sim.substeps=100000000", "--steps", "1"], "--set sim.substeps=100000000"),
        (["train", "--set", "num_threads=0", "--quiet"], "--set num_threads=0"),
        (["train", "--set", "seed=-1", "--quiet"], "--set seed=-1"),
        (["train", "--set", "total_steps=100000000000", "--quiet"], "--set total_steps=100000000000"),
        (["train-residual", "--set", "num_walkers=100000", "--quiet"], "--set num_walkers=100000"),
        (["train", "--set", "buffer_size=1000000000", "--quiet"], "--set buffer_size=1000000000"),
    ],
    ids=lambda v: v.split()[-1].split("=")[0] if isinstance(v, str) else None,
)
def test_cli_refuses_an_out_of_range_set_in_one_line_with_exit_2(tmp_path, args, named) -> None:
    if args[0].startswith("train"):
        args = [*args, "--out", str(tmp_path / "run")]
    done, elapsed = _crane(*args)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr[-2000:]
    assert len(lines) == 1 and named in lines[0] and "must be an integer in [" in lines[0], done.stderr
    assert elapsed < 60.0  # refused before any work starts (start-up, the imports, is most of it)
    assert not (tmp_path / "run" / "checkpoint.pt").exists()
