"""Argument types shared by the ``crane`` commands: numbers inside stated physical ranges.

An out-of-range value is an argparse error, so the message names the option (``argument --steps:
expected an integer in [1, 1000], got 0``) and the command exits with code 2 before any work starts.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

#: Largest seed the generators accept (numpy's SeedSequence takes any int >= 0; torch's manual_seed < 2**64).
MAX_SEED = 2**32 - 1


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse ``type`` for an integer in ``[lo, hi]``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer in [{lo}, {hi}], got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"expected an integer in [{lo}, {hi}], got {text}")
        return value

    return parse


def float_in(lo: float, hi: float, lo_open: bool = False) -> Callable[[str], float]:
    """An argparse ``type`` for a finite number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number in {interval}, got {text!r}") from None
        inside = math.isfinite(value) and (lo < value if lo_open else lo <= value) and value <= hi
        if not inside:
            raise argparse.ArgumentTypeError(f"expected a number in {interval}, got {text}")
        return value

    return parse


#: ``--seed``: an integer in [0, 2**32 - 1].
seed = int_in(0, MAX_SEED)


def writable_file(text: str) -> Path:
    """An argparse ``type`` for an output file whose folder exists (checked before any work starts)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder, expected a file name")
    if not path.resolve().parent.is_dir():
        folder = path.resolve().parent
        raise argparse.ArgumentTypeError(f"cannot write {text}: folder {folder} does not exist")
    return path


def key_value(text: str) -> tuple[str, str]:
    """An argparse ``type`` for ``--set KEY=VALUE``."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), value.strip()


def _convert(name: str, hint: str, text: str):
    """``text`` as the field's type: float, int, bool, str, a tuple of floats ("1,2"), or any of these
    or ``none`` for an optional field."""
    hint = hint.replace(" ", "")
    if hint.endswith("|None"):  # an optional setting: "none" clears it
        return None if text.lower() == "none" else _convert(name, hint[: -len("|None")], text)
    try:
        if hint == "bool":
            if text.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return text.lower() in ("true", "1")
        if hint == "int":
            return int(text)
        if hint == "float":
            value = float(text)
            if not math.isfinite(value):
                raise ValueError
            return value
        if hint == "str":
            return text
        if hint.startswith("tuple[float"):
            values = tuple(float(v) for v in text.split(","))
            if not all(math.isfinite(v) for v in values):
                raise ValueError
            if "..." not in hint and len(values) != hint.count("float"):
                raise ValueError
            return values
    except ValueError:
        raise ValueError(f"--set {name}={text}: expected {hint}") from None
    raise ValueError(f"--set {name}: a {hint} field cannot be set from the command line")


def add_set_option(parser: argparse.ArgumentParser, config: str, example: str) -> None:
    """Register ``--set KEY=VALUE`` (repeatable) for the settings of the dataclass named ``config``, a key
    a setting's dotted path (``group.field`` inside a group)."""
    parser.add_argument(
        "--set",
        type=key_value,
        action="append",
        metavar="KEY=VALUE",
        help=f"override a setting by its dotted path (repeatable; e.g. --set {example}; the settings of "
        f"{config}"
        + (
            "; sim.KEY=VALUE: a SimConfig field, e.g. sim.friction_mu=0.6)"
            if "WalkerConfig" in config
            else ")"
        ),
    )


def apply_overrides(config, pairs: list[tuple[str, str]] | None):
    """``config`` (a dataclass, possibly of groups) with ``--set KEY=VALUE`` pairs applied, a key the
    dotted path of a setting (``swing.clearance_m``); the dataclasses validate the values.

    Raises:
        ValueError: an unknown key (the message names the closest and the valid ones), a value of the
            wrong type, or one outside the setting's range (the message names the range).
    """
    from crane_dynamics.config_paths import leaf_fields, replace_paths, unknown_path_message
    from crane_dynamics.exceptions import SettingRangeError

    if not pairs:
        return config
    leaves = leaf_fields(config)
    changes = {}
    for key, text in pairs:
        if key not in leaves:
            raise ValueError(f"--set {unknown_path_message(key, config)}")
        changes[key] = _convert(key, leaves[key], text)
    try:
        return replace_paths(config, changes)
    except SettingRangeError as err:  # named as it was given: --set PATH=VALUE
        given = dict(pairs).get(err.path, repr(err.value))
        raise ValueError(f"--set {err.path}={given}: must be {err.rule}") from None


#: ``--set`` keys with this prefix set :class:`crane_dynamics.simulator.SimConfig` fields of a walk.
SIM_PREFIX = "sim."


def walk_overrides(preset_config, pairs: list[tuple[str, str]] | None):
    """``crane walk`` / ``walk-table``'s ``--set`` pairs: ``(walker config or None, sim dict)``.

    ``sim.KEY=VALUE`` sets a simulator field (checked against :class:`SimConfig`), any other key a
    walker field on top of ``preset_config``.

    Raises:
        ValueError: an unknown key or a bad value (the message names it and what is valid).
    """
    from crane_dynamics.simulator import SimConfig

    pairs = pairs or []
    sim_pairs = [(k[len(SIM_PREFIX) :], v) for k, v in pairs if k.startswith(SIM_PREFIX)]
    walker_pairs = [(k, v) for k, v in pairs if not k.startswith(SIM_PREFIX)]
    walker = apply_overrides(preset_config, walker_pairs) if walker_pairs else None
    try:
        sim_config = apply_overrides(SimConfig(), sim_pairs)
    except ValueError as err:
        raise ValueError(str(err).replace("--set ", f"--set {SIM_PREFIX}", 1)) from None
    sim = {key: getattr(sim_config, key) for key, _ in sim_pairs}
    from crane_rl.walking.walks import WalkSpec

    WalkSpec(sim=sim).validate()  # the spec's own fields (period, integrator, ...) are not set through sim
    return walker, sim


__all__ = [
    "SIM_PREFIX",
    "MAX_SEED",
    "add_set_option",
    "apply_overrides",
    "float_in",
    "int_in",
    "key_value",
    "seed",
    "walk_overrides",
    "writable_file",
]
