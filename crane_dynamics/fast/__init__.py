"""The fast backend: CRANE's pinned-chain dynamics generated as C from its Pinocchio model, and the
single-support control periods of compiled controllers run in C (``SimConfig(backend="fast")``).

* :mod:`~crane_dynamics.fast.tracer` records scalar arithmetic as straight-line C;
* :mod:`~crane_dynamics.fast.codegen` writes the planar ABA / RNEA / frame positions of a model
  (``python -m crane_dynamics.fast.codegen`` rewrites the committed ``pinned_dynamics.c``);
* ``tick.c`` (hand-written) holds RK4 and the compiled ticks; :mod:`~crane_dynamics.fast.build` compiles
  it with the generated dynamics once per source (cached); :mod:`~crane_dynamics.fast.kernel` is the
  ctypes view.
"""

from crane_dynamics.fast.build import FastBackendError
from crane_dynamics.fast.kernel import CompiledTicks, FastDynamics

__all__ = ["CompiledTicks", "FastBackendError", "FastDynamics"]
