"""Hybrid dynamics of the CRANE planar biped: model, terrain, simulator, joint-level controllers.

The model names below (:class:`CraneModel`, :func:`load_crane`, ...) are imported on first use (PEP 562),
so importing this package, or a light module of it such as :mod:`crane_dynamics.exceptions`, does not
load Pinocchio: the ``crane`` command answers ``--help`` without it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from crane_dynamics.exceptions import CraneError, ModelError, StateError, TerrainError

if TYPE_CHECKING:
    from crane_dynamics.model import (
        FOOT_FRAMES,
        JOINT_NAMES,
        CraneModel,
        CraneParameters,
        default_crane,
        load_crane,
        load_floating_model,
    )

#: Public names of :mod:`crane_dynamics.model`, imported from it on first access.
_MODEL_NAMES = (
    "FOOT_FRAMES",
    "JOINT_NAMES",
    "CraneModel",
    "CraneParameters",
    "default_crane",
    "load_crane",
    "load_floating_model",
)


def __getattr__(name: str):
    if name in _MODEL_NAMES:
        from crane_dynamics import model

        return getattr(model, name)
    if name == "__version__":
        from crane_dynamics.version import package_version

        return package_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_MODEL_NAMES, "__version__"])


__all__ = [
    "FOOT_FRAMES",
    "JOINT_NAMES",
    "CraneError",
    "CraneModel",
    "CraneParameters",
    "ModelError",
    "StateError",
    "TerrainError",
    "__version__",
    "default_crane",
    "load_crane",
    "load_floating_model",
]
