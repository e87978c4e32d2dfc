"""The fast backend (``SimConfig(backend="fast")``, the default): the quiet single-support control periods of
controllers with a compiled form run compiled, on dynamics generated from the same Pinocchio model.

* :mod:`~crane_dynamics.fast.tracer` records scalar arithmetic as straight-line code;
  :mod:`~crane_dynamics.fast.codegen` writes the planar ABA / RNEA / frame positions of a model from it as
  Python (``python -m crane_dynamics.fast.codegen`` rewrites the committed ``pinned_dynamics.py``);
* the kernels — :mod:`crane_dynamics.kernels` (the simulator's period, the timed gait, PD and HF), and
  above it the walker's (:mod:`crane_rl.walking.kernels`) — are the same functions the Python classes run
  on the reference backend, compiled by numba (:mod:`~crane_dynamics.fast.jit`, once per source, cached on
  disk) and driven in chunks by :mod:`~crane_dynamics.fast.timed`;
* :mod:`~crane_dynamics.fast.compiled_form` decides which objects have a compiled form.
"""

from crane_dynamics.fast.build import FastBackendError

__all__ = ["FastBackendError"]
