"""Exceptions of crane_dynamics, all deriving from :class:`CraneError`."""

from __future__ import annotations


class CraneError(Exception):
    """Base class of every error raised on purpose by the crane packages."""


class ModelError(CraneError, ValueError):
    """The robot description is missing, malformed or lacks a required link, joint or frame."""


class TerrainError(CraneError, ValueError):
    """A terrain was asked for by an unknown name or with invalid parameters."""


class StateError(CraneError, ValueError):
    """A state or input is not finite, has the wrong shape, or lies outside the valid range."""


class SettingRangeError(CraneError, ValueError):
    """A configuration setting is not a number inside its valid range
    (:data:`crane_dynamics.config_paths.Range`; the message names the setting's dotted path).

    Attributes:
        owner: the configuration class whose setting it is (the outermost one the path starts from).
        path: the setting's dotted path in ``owner`` (``"swing.clearance_m"``).
        rule: what the value must be (``"a number in [0, 0.3] (m)"``).
        value: the value refused.
    """

    def __init__(self, owner: str, path: str, rule: str, value: object) -> None:
        self.owner, self.path, self.rule, self.value = owner, path, rule, value
        super().__init__(f"{owner}: {path} must be {rule}, got {value!r}")

    def within(self, owner: str, group: str) -> SettingRangeError:
        """The same error seen from the configuration ``owner`` that holds this one as ``group``."""
        return SettingRangeError(owner, f"{group}.{self.path}", self.rule, self.value)
