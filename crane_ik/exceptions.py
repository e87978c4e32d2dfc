"""Exceptions of crane_ik, all deriving from :class:`IKError` (itself a :class:`CraneError`).

The input errors also derive from :class:`ValueError`, so the ``crane`` command line reports them as one
line with exit code 2.
"""

from __future__ import annotations

from crane_dynamics.exceptions import CraneError


class IKError(CraneError):
    """Base class of every error raised on purpose by crane_ik."""


class InvalidTargetError(IKError, ValueError):
    """A foot target is not a finite (x, z) pair [m]."""


class InvalidConfigurationError(IKError, ValueError):
    """A joint configuration has the wrong shape or is not finite."""


class StartOutsideLimitsError(IKError, ValueError):
    """The start configuration of a limited method lies outside its joint limits."""


class UnknownMethodError(IKError, ValueError):
    """An IK method was asked for by a name that is not registered."""


class InvalidOptionError(IKError, ValueError):
    """A method or planner option is out of range (negative damping, zero duration, ...)."""


class KinematicsError(IKError, ValueError):
    """A model lacks the foot frame, base frame or joints a :class:`FootKinematics` was asked for."""


class SolverFailedError(IKError):
    """A QP backend reported a failure on a box QP that is always feasible and strictly convex."""
