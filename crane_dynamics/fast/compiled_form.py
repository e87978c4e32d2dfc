"""Which objects have a compiled form, and what the compiled loops share.

:func:`mirrors` decides whether the kernels are an object's compiled form (exactly the class they are the
code of, nothing replaced on the instance); anything else runs on the reference loop, said once per class
(:class:`ReferenceLoopWarning`). The margins are how close to a guard's bound a compiled loop hands the
period to the reference code.
"""

from __future__ import annotations

import inspect
import warnings

#: Within these margins of a bound the compiled loop hands the tick to the reference code, which
#: decides (so both backends take the same decisions unless their states differ by more).
FORCE_MARGIN_N = 1e-6
LENGTH_MARGIN_M = 1e-9
ANGLE_MARGIN_RAD = 1e-9
SPEED_MARGIN_RADPS = 1e-9


class ReferenceLoopWarning(RuntimeWarning):
    """An object the fast backend would compile is a subclass of, or a patched instance of, a class whose
    compiled form the kernels are: the rollout runs on the reference loop instead (said once per class and
    process)."""


_said_reference_loop: set[type] = set()


def _replaced_methods(obj, cls: type) -> list[str]:
    """The methods of ``cls`` that ``obj`` replaces in its own ``__dict__`` (monkeypatched on the
    instance)."""
    own = getattr(obj, "__dict__", None)
    if not own:
        return []
    names = set()
    for klass in cls.__mro__[:-1]:  # not object
        for name, value in vars(klass).items():
            if name.startswith("__"):
                continue
            if inspect.isfunction(value) or isinstance(value, (staticmethod, classmethod, property)):
                names.add(name)
    return sorted(name for name in names if name in own)


def mirrors(obj, cls: type) -> bool:
    """Whether the kernels are ``obj``'s compiled form: it is exactly a ``cls`` (the kernels are that
    class's code, not a subclass's overrides) and replaces none of its methods on the instance.

    A subclass of ``cls`` or an instance with a replaced method gets False and one
    :class:`ReferenceLoopWarning` per class and process saying it runs on the reference loop; an object of
    an unrelated type gets False silently (it simply has no compiled form).
    """
    kind = type(obj)
    if kind is cls:
        replaced = _replaced_methods(obj, cls)
        if not replaced:
            return True
        why = f"a {cls.__name__} with {', '.join(replaced)} replaced on the instance"
    elif isinstance(obj, cls):
        why = f"{kind.__qualname__} (a subclass of {cls.__name__})"
    else:
        return False
    if kind not in _said_reference_loop:
        _said_reference_loop.add(kind)
        warnings.warn(
            f"{why} runs on the reference loop: the kernels are the compiled form of the exact classes only",
            ReferenceLoopWarning,
            stacklevel=2,
        )
    return False


_said_no_form: set[str] = set()


def no_compiled_form(what: str) -> None:
    """Say once per process (per ``what``) that ``what`` has no compiled form, so the rollout runs on the
    reference loop (one :class:`ReferenceLoopWarning`); returns None, for ``return no_compiled_form(...)``
    in a compiler that gives up."""
    if what not in _said_no_form:
        _said_no_form.add(what)
        warnings.warn(
            f"{what} has no compiled form: the rollout runs on the reference loop (the same results, slower)",
            ReferenceLoopWarning,
            stacklevel=3,
        )


#: The timed gait's settings the compiled code reads: ``TIMED_GAIT`` (:mod:`crane_dynamics.kernels.records`)
#: field -> field of :class:`~crane_dynamics.gait.GaitConfig`
#: (:func:`crane_dynamics.fast.timed.timed_gait_record` packs from it; the joint controller by
#: :func:`crane_dynamics.fast.timed.joint_ctrl_record`, the leg lengths
#: from the model).
TIMED_GAIT_SETTINGS: dict[str, str] = {
    "step_time_s": "step_time_s",
    "torso_lean_rad": "torso_lean_rad",
    "stance_knee_rad": "stance_knee_rad",
    "step_angle_rad": "step_angle_rad",
    "swing_knee_peak_rad": "swing_knee_peak_rad",
    "swing_knee_end_rad": "swing_knee_end_rad",
    "target_speed_mps": "target_speed_mps",
    "speed_gain_rad_per_mps": "speed_gain_rad_per_mps",
    "gravity_compensation": "gravity_compensation",
}


__all__ = [
    "ANGLE_MARGIN_RAD",
    "FORCE_MARGIN_N",
    "LENGTH_MARGIN_M",
    "SPEED_MARGIN_RADPS",
    "TIMED_GAIT_SETTINGS",
    "ReferenceLoopWarning",
    "mirrors",
    "no_compiled_form",
]
