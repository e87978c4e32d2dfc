"""The names the simulator and the terrains accept, in a module that imports nothing.

The ``crane`` command line lists them as choices in its ``--help`` without importing numpy or Pinocchio;
:mod:`crane_dynamics.simulator` and :mod:`crane_dynamics.terrain` take them from here, so each list is
written once.
"""

from __future__ import annotations

#: Integrators of the single-support ODE: fixed-step RK4, or semi-implicit Euler.
INTEGRATORS = ("rk4", "semi-implicit-euler")
#: ``"fast"``: compiled dynamics and, for a controller with a compiled form, compiled ticks
#: (:mod:`crane_dynamics.fast`); ``"reference"``: Pinocchio called from the simulator's Python loop.
BACKENDS = ("fast", "reference")
#: What the simulator does when the stance foot would pull or slip or a joint overspeeds.
PHYSICS_CHECKS = ("stop", "record")
#: ``"frictional"``: per-foot contact modes (air, stick, slide) on Pinocchio's contact solver;
#: ``"pinned"``: the paper's model (a pinned stance foot, instantaneous double support).
CONTACT_MODELS = ("frictional", "pinned")
#: Terrain names, in the order of :data:`crane_dynamics.terrain.TERRAINS` (their builders).
TERRAIN_NAMES = ("flat", "stairs", "stones", "random-stones")

__all__ = ["BACKENDS", "CONTACT_MODELS", "INTEGRATORS", "PHYSICS_CHECKS", "TERRAIN_NAMES"]
