"""The names and ranges of a deviation-task training, in a module that imports nothing.

The ``crane train`` and ``crane train-grid`` parsers list them in ``--help`` without importing torch or
TorchRL; :mod:`crane_rl.learning.agents`, :mod:`crane_rl.learning.deviation_env` and
:mod:`crane_rl.learning.training` take them from here, so each is written once.
"""

from __future__ import annotations

#: ``cddpg``: the actor with the eq. 16–17 constraint layer; ``ddpg``: the conventional baseline, whose
#: episode ends on a constraint violation.
METHODS = ("cddpg", "ddpg")
#: Training states 1..4: the quadrant of the initial (hip, knee) deviation (the paper's Fig. 7 a–d).
TRAINING_STATES = (1, 2, 3, 4)
#: Largest |e_max| a deviation task may use [rad]: a correction of the swing-leg reference, well inside the
#: joint range (the paper's 0.3 / 0.4 rad; HF's measured deviations are below 0.13 rad).
MAX_DEVIATION_RAD = 0.6

__all__ = ["MAX_DEVIATION_RAD", "METHODS", "TRAINING_STATES"]
