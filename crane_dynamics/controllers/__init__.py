"""Joint-level controllers: PD and the paper's human-simulated fuzzy (HF) controller."""

from crane_dynamics.controllers.base import JointController
from crane_dynamics.controllers.hf import HFConfig, HFController
from crane_dynamics.controllers.pd import PDController

__all__ = ["HFConfig", "HFController", "JointController", "PDController"]
