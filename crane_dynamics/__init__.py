"""Hybrid dynamics of the CRANE planar biped: model, terrain, simulator, joint-level controllers."""

from crane_dynamics.exceptions import CraneError, ModelError, StateError, TerrainError
from crane_dynamics.model import (
    FOOT_FRAMES,
    JOINT_NAMES,
    CraneModel,
    CraneParameters,
    default_crane,
    load_crane,
    load_floating_model,
)

__all__ = [
    "FOOT_FRAMES",
    "JOINT_NAMES",
    "CraneError",
    "CraneModel",
    "CraneParameters",
    "ModelError",
    "StateError",
    "TerrainError",
    "default_crane",
    "load_crane",
    "load_floating_model",
]
