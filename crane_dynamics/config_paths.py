"""Dotted paths into nested configuration dataclasses (``"swing.clearance_m"``): the leaves of a
configuration, a copy with some of them replaced, a configuration rebuilt from its plain dict, and the
valid range of every numeric leaf.

One implementation for every nested config of the project (the walker's, the simulator's, the trainers'),
used by the Python API (``WalkerConfig.with_overrides``) and the command line's ``--set KEY=VALUE`` alike.

Ranges: a config class lists its numeric fields' physical ranges in a ``RANGES`` class attribute
(``{field name: Range(lo, hi, ...)}``) and calls :func:`check_ranges` first thing in its
``__post_init__``; a value outside (or not a finite number, or a tuple of the wrong length) raises
:class:`~crane_dynamics.exceptions.SettingRangeError` naming the dotted path and the range, for Python
users and ``--set`` alike.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np

from crane_dynamics.exceptions import SettingRangeError

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class Range:
    """The valid values of a numeric setting (each element, for a tuple of numbers).

    Attributes:
        lo, hi: the bounds, in the setting's unit.
        lo_open, hi_open: the bound itself is excluded.
        why: what the bounds rest on (memory, run time, physics), told with the refusal.
        max_items: most elements of a tuple of any length (``tuple[int, ...]``).
        off: a value outside the range that is also valid, turning the check it sets off (``math.inf``
            for a fall threshold); None: none.
    """

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False
    why: str = ""
    max_items: int | None = None
    off: float | None = None

    def __post_init__(self) -> None:
        if not self.lo <= self.hi:
            raise ValueError(f"Range: lo ({self.lo}) must be <= hi ({self.hi})")

    def interval(self) -> str:
        """``"[lo, hi]"``, ``"(lo, hi]"``, ..."""
        left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        return f"{left}{_number(self.lo)}, {_number(self.hi)}{right}"

    def contains(self, value: float) -> bool:
        if self.off is not None and value == self.off:
            return True
        above = self.lo < value if self.lo_open else self.lo <= value
        return above and (value < self.hi if self.hi_open else value <= self.hi)


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) >= 1 else f"{x:g}"


def _is_real(value: Any) -> bool:
    real = isinstance(value, int | float | np.integer | np.floating)
    return real and not isinstance(value, bool | np.bool_)


def _range_rule(rng: Range, hint: str) -> tuple[str, int | None, bool]:
    """``(rule text, fixed length or None, integers only)`` of a field with type ``hint``."""
    hint = hint.replace(" ", "").removesuffix("|None")
    integer = hint in ("int", "tuple[int,...]") or (hint.startswith("tuple[int") and "float" not in hint)
    kind = "integer" if integer else "number"
    why = f" ({rng.why})" if rng.why else ""
    if rng.off is not None:
        why = f" or {rng.off:g} (off){why}"
    if not hint.startswith("tuple["):
        return f"{'an' if integer else 'a'} {kind} in {rng.interval()}{why}", None, integer
    if hint.endswith(",...]"):
        most = f" (at most {rng.max_items})" if rng.max_items else ""
        return f"{kind}s{most} each in {rng.interval()}{why}", None, integer
    length = hint.count(",") + 1
    return f"{length} {kind}s each in {rng.interval()}{why}", length, integer


def check_ranges(config: Any) -> None:
    """Check every field ``type(config).RANGES`` names (see the module docstring); a ``| None`` field may
    be None.

    Raises:
        SettingRangeError: the first field whose value is outside its range, not a finite number (an
            integer, for an int field), or a tuple of the wrong length.
    """
    hints = {f.name: str(f.type) for f in dataclasses.fields(config)}
    for name, rng in getattr(type(config), "RANGES", {}).items():
        if name not in hints:
            raise TypeError(f"{type(config).__name__}.RANGES names {name!r}, which is not a field")
        value, hint = getattr(config, name), hints[name]
        if value is None and hint.replace(" ", "").endswith("|None"):
            continue
        rule, length, integer = _range_rule(rng, hint)
        if rule.startswith(("a ", "an ")):
            items = [value]
        elif isinstance(value, tuple | list | np.ndarray) and np.ndim(value) == 1:
            items = list(value)
            too_many = rng.max_items is not None and len(items) > rng.max_items
            if too_many or (length is not None and len(items) != length):
                items = None
        else:
            items = None
        ok = items is not None and all(
            _is_real(v)
            and (not integer or isinstance(v, int | np.integer))
            and (math.isfinite(v) or v == rng.off)
            and rng.contains(v)
            for v in items
        )
        if not ok:
            raise SettingRangeError(type(config).__name__, name, rule, value)


def range_of(config: Any, path: str) -> Range | None:
    """The :class:`Range` of the leaf at dotted ``path`` of ``config`` (None: the leaf has none)."""
    head, _, leaf = path.rpartition(".")
    owner = _group_at(config, head) if head else config
    return None if owner is None else getattr(type(owner), "RANGES", {}).get(leaf)


def _is_config(value: Any) -> bool:
    return dataclasses.is_dataclass(value) and not isinstance(value, type)


def leaf_fields(config: Any) -> dict[str, str]:
    """Every settable leaf of ``config`` as ``{dotted path: type hint}`` (a field whose value is itself a
    dataclass is a group: its leaves are listed, not the group)."""
    leaves: dict[str, str] = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if _is_config(value):
            leaves.update({f"{f.name}.{k}": v for k, v in leaf_fields(value).items()})
        else:
            leaves[f.name] = str(f.type)
    return leaves


def unknown_path_message(path: str, config: Any) -> str:
    """``path: no such setting``, with the closest valid paths (or all of them) named; for a group, its
    fields; for a name the config's class lists in ``RENAMED_SETTINGS`` (old name → path), its path."""
    group = _group_at(config, path)
    if group is not None:
        fields = ", ".join(f"{path}.{k}" for k in leaf_fields(group))
        return f"{path} is a group of settings ({type(group).__name__}); set its fields: {fields}"
    leaves = sorted(leaf_fields(config))
    renamed = getattr(type(config), "RENAMED_SETTINGS", {}).get(path)
    if renamed is not None:
        return f"{path}: renamed {renamed} (settings are named by group.field)"
    flat = {leaf.replace(".", "_"): leaf for leaf in leaves}
    words = set(path.replace(".", "_").split("_"))
    close = [leaf for leaf in leaves if leaf.rsplit(".", 1)[-1] == path]
    if len(words) > 1:  # the same words in another order or grouping ("smooth_swing": "swing.smooth")
        close += [leaf for leaf in leaves if words <= set(leaf.replace(".", "_").split("_"))][:3]
    close += [
        flat[m] for m in difflib.get_close_matches(path.replace(".", "_"), list(flat), n=3, cutoff=0.75)
    ]
    close = list(dict.fromkeys(close))
    if close:
        return f"{path}: no such setting; did you mean {' or '.join(close)}? (valid: {', '.join(leaves)})"
    return f"{path}: no such setting; valid: {', '.join(leaves)}"


def replace_paths(config: T, changes: Mapping[str, Any]) -> T:
    """A copy of ``config`` with the leaves at dotted paths replaced (each group's own validation runs
    on its new values).

    Args:
        config: a (frozen) dataclass, possibly holding dataclass groups.
        changes: ``{"group.field": value}`` (or ``{"field": value}`` for a top-level field; a whole
            group may be given as an instance of its class).

    Raises:
        ValueError: a path that names no field (the message lists the valid ones), a value the
            config's validation rejects, or a leaf the config derives from its other settings (it
            would silently keep its own value).
    """
    leaves = leaf_fields(config)
    for path, value in changes.items():
        if path in leaves:
            continue
        group = _group_at(config, path)
        if group is None or not isinstance(value, type(group)):
            raise ValueError(unknown_path_message(path, config))
    changed = _replace(config, changes)
    for path, value in changes.items():  # a config that derives a leaf itself must not drop a change
        if any(other.startswith(path + ".") for other in changes):
            continue  # a whole group with some of its fields changed as well
        stored = _value_at(changed, path)
        if not _same(stored, value):
            raise ValueError(
                f"{path}: {type(config).__name__} keeps {stored!r}, not the {value!r} asked (it derives or "
                "converts this setting itself)"
            )
    return changed


def _value_at(config: Any, path: str) -> Any:
    for name in path.split("."):
        config = getattr(config, name)
    return config


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True  # NaN kept as NaN: the config's own validation speaks for it
    try:
        return bool(a == b) or (isinstance(a, tuple | list) and tuple(a) == tuple(b))
    except (TypeError, ValueError):  # arrays: element-wise comparison
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))


def _group_at(config: Any, path: str) -> Any:
    """The group (a dataclass value) at ``path`` in ``config``, or None."""
    value = config
    for name in path.split("."):
        if not _is_config(value) or name not in {f.name for f in dataclasses.fields(value)}:
            return None
        value = getattr(value, name)
    return value if _is_config(value) else None


def _replace(config: T, changes: Mapping[str, Any]) -> T:
    inner: dict[str, dict[str, Any]] = {}
    direct: dict[str, Any] = {}
    for path, value in changes.items():
        head, _, rest = path.partition(".")
        if rest:
            inner.setdefault(head, {})[rest] = value
        else:
            direct[head] = value
    for head, group_changes in inner.items():
        try:
            direct[head] = _replace(direct.get(head, getattr(config, head)), group_changes)
        except SettingRangeError as err:  # named from the config the path starts at
            raise err.within(type(config).__name__, head) from None
    return dataclasses.replace(config, **direct)  # type: ignore[type-var]


def from_plain(cls: type[T], data: Mapping[str, Any]) -> T:
    """The config of class ``cls`` from its plain dict (``dataclasses.asdict``'s nesting; lists become
    tuples where the field is a tuple).

    Raises:
        ValueError: an unknown or misspelled key (named), or a value the config rejects.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"{cls.__name__}: expected a mapping of its fields, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown field(s) {', '.join(unknown)}; valid: {', '.join(fields)}")
    values = {}
    for name, value in data.items():
        hint = hints[name]
        if dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            try:
                value = from_plain(hint, value)
            except SettingRangeError as err:
                raise err.within(cls.__name__, name) from None
        elif isinstance(value, list) and _allows_tuple(hint):
            value = _tuples(value)
        values[name] = value
    return cls(**values)


def _allows_tuple(hint: Any) -> bool:
    """``tuple[...]``, or a union with one (``tuple[float, float] | None``)."""
    if typing.get_origin(hint) is tuple:
        return True
    return any(_allows_tuple(arg) for arg in typing.get_args(hint)) if _is_union(hint) else False


def _is_union(hint: Any) -> bool:
    return typing.get_origin(hint) in (typing.Union, types.UnionType)


def _tuples(value: Any) -> Any:
    """JSON's lists back as tuples, nested ones too."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


__all__ = [
    "Range",
    "check_ranges",
    "from_plain",
    "leaf_fields",
    "range_of",
    "replace_paths",
    "unknown_path_message",
]
