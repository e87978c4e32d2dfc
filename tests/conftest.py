"""Fixtures shared by the test modules (pytest picks this file up from ``tests/``).

Each is module-scoped, as the copies it replaces were; the model itself is loaded once per process
(:func:`crane_dynamics.model.default_crane` is cached), and only by a test that asks for it: a test
module that needs no model does not pay for Pinocchio's import.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    import numpy as np

    from crane_dynamics.model import CraneModel


@pytest.fixture(scope="module")
def crane() -> CraneModel:
    """The shipped CRANE model (floating and pinned Pinocchio models, parameters)."""
    from crane_dynamics.model import default_crane

    return default_crane()


@pytest.fixture(scope="module")
def limits() -> tuple[np.ndarray, np.ndarray]:
    """The shipped model's joint position limits ``(lower, upper)`` [rad], shape (4,) each."""
    import numpy as np

    from crane_dynamics.model import default_crane

    params = default_crane().params
    return np.asarray(params.lower_limits_rad, dtype=float), np.asarray(params.upper_limits_rad, dtype=float)
