"""The names and ranges a walking run accepts, in a module that imports nothing.

The ``crane walk`` and ``crane walk-table`` parsers list them in ``--help`` without importing the walker
(numpy, SciPy, Pinocchio); :mod:`crane_rl.walking.walks` and :mod:`crane_rl.walking.walker_config` take
them from here, so each list is written once.
"""

from __future__ import annotations

#: Joint controllers of a walk: PD, the paper's HF, HF + the offline CDDPG corrector, HF + the residual
#: trained in the closed loop.
CONTROLLERS = ("pd", "hf", "hfcddpg", "hfcddpg-cl")
#: Controllers that are HF tracking a learned correction of the swing-leg reference.
CORRECTED_CONTROLLERS = ("hfcddpg", "hfcddpg-cl")
#: Physics engines a walk runs in: crane's own hybrid simulator, or MuJoCo driving the same walker
#: (:mod:`crane_rl.walking.mujoco_engine`; needs the ``mujoco`` package).
ENGINES = ("crane", "mujoco")
#: ``foothold``: the paper's chain; ``timed``: the time-based baseline.
GAITS = ("foothold", "timed")
#: Walker presets, in the order of :data:`crane_rl.walking.walker_config.WALKER_PRESETS` (their builders):
#: the default walker (its stance foot only pushes) and the legacy one of the earlier tables.
WALKER_PRESET_NAMES = ("default", "legacy")

#: Physically sensible ranges of a run's numbers (``WalkSpec.validate`` and ``crane walk --help``):
#: touchdowns; control period [s] (the gains are tuned at 1 kHz: a 2 ms period slips within 10 ms);
#: start-pose noise std [rad]; riser height / stone height amplitude [m] (CRANE's leg is 0.70 m long);
#: stone spacing, stair tread or free step [m]; seed.
WALK_LIMITS: dict[str, tuple[float, float]] = {
    "steps": (1, 1000),
    "control_dt_s": (2.5e-4, 1e-3),
    "init_noise_rad": (0.0, 0.1),
    "height_m": (0.0, 0.1),
    "step_length_m": (0.1, 0.6),
    "seed": (0, 2**32 - 1),
}

__all__ = ["CONTROLLERS", "CORRECTED_CONTROLLERS", "ENGINES", "GAITS", "WALKER_PRESET_NAMES", "WALK_LIMITS"]
