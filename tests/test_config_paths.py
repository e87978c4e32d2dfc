"""Tests of :mod:`crane_dynamics.config_paths`: leaves, dotted replacement, plain-dict round trips."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import pytest

from crane_dynamics.config_paths import from_plain, leaf_fields, replace_paths


@dataclass(frozen=True)
class Inner:
    gain: float = 1.0
    limits: tuple[float, float] = (0.0, 1.0)

    def __post_init__(self) -> None:
        if self.gain < 0:
            raise ValueError(f"gain must be >= 0, got {self.gain}")


@dataclass(frozen=True)
class Outer:
    name: str = "a"
    inner: Inner = field(default_factory=Inner)
    other: Inner = field(default_factory=lambda: Inner(gain=2.0))


def test_leaves_are_the_dotted_paths_of_the_non_group_fields() -> None:
    assert leaf_fields(Outer()) == {
        "name": "str",
        "inner.gain": "float",
        "inner.limits": "tuple[float, float]",
        "other.gain": "float",
        "other.limits": "tuple[float, float]",
    }


def test_replace_changes_only_the_named_leaves_and_validates() -> None:
    base = Outer()
    changed = replace_paths(base, {"inner.gain": 3.0, "name": "b", "other.limits": (1.0, 2.0)})
    assert changed == Outer("b", Inner(3.0), Inner(2.0, (1.0, 2.0)))
    assert base == Outer()  # a copy: the original is unchanged
    assert replace_paths(base, {"inner": Inner(5.0)}).inner.gain == 5.0  # a whole group, as its class
    with pytest.raises(ValueError, match="gain must be >= 0"):  # the group's own validation runs
        replace_paths(base, {"inner.gain": -1.0})


@pytest.mark.parametrize(
    ("path", "message"),
    [
        ("inner.gian", "inner.gian: no such setting; did you mean inner.gain"),
        ("gain", "did you mean inner.gain or other.gain"),
        ("inner", "inner is a group of settings (Inner); set its fields: inner.gain, inner.limits"),
        ("name.x", "name.x: no such setting"),
        ("nothing", "valid: inner.gain, inner.limits, name, other.gain, other.limits"),
    ],
)
def test_a_bad_path_names_what_is_valid(path: str, message: str) -> None:
    with pytest.raises(ValueError) as err:
        replace_paths(Outer(), {path: 1.0})
    assert message in str(err.value)


@dataclass
class Derived:
    """Like TrainConfig: ``inner.gain`` follows ``level``, whatever it was set to."""

    level: float = 1.0
    inner: Inner = field(default_factory=Inner)

    def __post_init__(self) -> None:
        self.inner = Inner(gain=2.0 * self.level, limits=self.inner.limits)


def test_a_leaf_the_config_derives_itself_is_refused_not_dropped() -> None:
    assert replace_paths(Derived(), {"level": 2.0, "inner.limits": (0.0, 3.0)}).inner == Inner(
        4.0, (0.0, 3.0)
    )
    with pytest.raises(
        ValueError, match=r"inner.gain: Derived keeps 2.0, not the 7.0 asked \(it derives or converts"
    ):
        replace_paths(Derived(), {"inner.gain": 7.0})


def test_plain_dicts_read_back_equal_and_unknown_keys_are_named() -> None:
    config = Outer("z", Inner(0.5, (0.1, 0.2)))
    plain = json.loads(json.dumps(asdict(config)))  # tuples become lists in JSON
    assert from_plain(Outer, plain) == config
    with pytest.raises(ValueError, match="Inner: unknown field.*gian"):
        from_plain(Outer, {"inner": {"gian": 1.0}})
    with pytest.raises(ValueError, match="expected a mapping"):
        from_plain(Outer, [1, 2])  # type: ignore[arg-type]


def test_a_group_and_one_of_its_fields_together() -> None:
    changed = replace_paths(Outer(), {"inner": Inner(5.0), "inner.limits": (2.0, 3.0)})
    assert changed.inner == Inner(5.0, (2.0, 3.0))


def test_nan_is_left_to_the_configs_validation() -> None:
    @dataclass(frozen=True)
    class Rate:
        lr: float = 1e-3

        def __post_init__(self) -> None:
            if not self.lr > 0:
                raise ValueError(f"lr must be > 0, got {self.lr}")

    with pytest.raises(ValueError, match="lr must be > 0, got nan"):
        replace_paths(Rate(), {"lr": float("nan")})


@dataclass(frozen=True)
class Shapes:
    optional: tuple[float, float] | None = None
    nested: tuple[tuple[str, float], ...] = (("a", 1.0),)


def test_optional_and_nested_tuples_survive_json() -> None:
    config = Shapes((1.0, 2.0), (("x", 0.3), ("y", 0.4)))
    assert from_plain(Shapes, json.loads(json.dumps(asdict(config)))) == config
    assert from_plain(Shapes, {"optional": None}) == Shapes()


def test_renamed_settings_are_answered_with_their_path() -> None:
    @dataclass(frozen=True)
    class Renamed:
        RENAMED_SETTINGS = {"inner_gain": "inner.gain"}  # noqa: RUF012 - a class-level table
        inner: Inner = field(default_factory=Inner)

    with pytest.raises(ValueError, match=r"inner_gain: renamed inner.gain"):
        replace_paths(Renamed(), {"inner_gain": 1.0})
