"""Exceptions of crane_dynamics, all deriving from :class:`CraneError`."""


class CraneError(Exception):
    """Base class of every error raised on purpose by the crane packages."""


class ModelError(CraneError, ValueError):
    """The robot description is missing, malformed or lacks a required link, joint or frame."""


class TerrainError(CraneError, ValueError):
    """A terrain was asked for by an unknown name or with invalid parameters."""


class StateError(CraneError, ValueError):
    """A state or input is not finite, has the wrong shape, or lies outside the valid range."""
