"""crane_ik.exceptions: one hierarchy under CraneError; input errors are ValueErrors (CLI exit code 2)."""

import pytest

from crane_dynamics.exceptions import CraneError
from crane_ik import exceptions as ex


@pytest.mark.parametrize(
    "cls",
    [
        ex.InvalidTargetError,
        ex.InvalidConfigurationError,
        ex.StartOutsideLimitsError,
        ex.UnknownMethodError,
        ex.InvalidOptionError,
        ex.KinematicsError,
    ],
)
def test_input_errors_are_ik_crane_and_value_errors(cls):
    assert issubclass(cls, ex.IKError)
    assert issubclass(cls, CraneError)
    assert issubclass(cls, ValueError)


def test_solver_failure_is_an_ik_error_but_not_a_user_input_error():
    assert issubclass(ex.SolverFailedError, ex.IKError)
    assert not issubclass(ex.SolverFailedError, ValueError)
