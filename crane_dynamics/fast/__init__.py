"""The fast backend (``SimConfig(backend="fast")``, the default): the quiet single-support control periods of
controllers with a compiled form run compiled, on dynamics generated from the same Pinocchio model.

* :mod:`~crane_dynamics.fast.tracer` records scalar arithmetic as straight-line code;
  :mod:`~crane_dynamics.fast.codegen` writes the planar ABA / RNEA / frame positions of a model from it, as
  C and as Python (``python -m crane_dynamics.fast.codegen`` rewrites the committed ``pinned_dynamics.c``
  and ``pinned_dynamics.py``);
* the timed gait (PD or HF joint control) runs the kernels of :mod:`crane_dynamics.kernels` — the same
  functions its Python classes run on the reference backend — compiled by numba
  (:mod:`~crane_dynamics.fast.jit`, once per source, cached) and driven by :mod:`~crane_dynamics.fast.timed`;
* the foothold walker runs the hand-written ``tick.c`` / ``foothold.c`` over the generated C, compiled by
  :mod:`~crane_dynamics.fast.build` once per source (cached); :mod:`~crane_dynamics.fast.kernel` is the
  ctypes view.
"""

from crane_dynamics.fast.build import FastBackendError
from crane_dynamics.fast.kernel import CompiledTicks, FastDynamics

__all__ = ["CompiledTicks", "FastBackendError", "FastDynamics"]
