"""The kinds of things that happen in a rollout: :class:`EventKind`.

``Event.kind`` is one of them and ``SimResult.termination`` one of them too (``steps_done``,
``time_limit`` or the failure that ended the run). Members are strings (``EventKind.SLIP == "slip"``,
``str()`` and formatting give the value, JSON writes the value), so code and files that compare or store
the plain names keep working.
"""

from __future__ import annotations

import enum


class EventKind(str, enum.Enum):
    """What happened (the value is the name used in results and files)."""

    #: A touchdown (its detail says ``valid`` or the impact's problems).
    TOUCHDOWN = "touchdown"
    #: The robot fell: torso pitch, hip height or a knee on the ground.
    FALL = "fall"
    #: The swing foot fell into a gap between stones.
    MISSED_STONE = "missed_stone"
    #: The swing foot went into the ground before lifting off, or landed behind the stance foot.
    TOE_SCUFF = "toe_scuff"
    #: The swing foot hit a stair riser.
    RISER_HIT = "riser_hit"
    #: The swing foot hit a stone's (or another terrain's) vertical face.
    EDGE_HIT = "edge_hit"
    #: The impact pulled, slipped or left the trailing foot on the ground.
    INVALID_IMPACT = "invalid_impact"
    #: The stance foot would pull on the ground.
    LIFT_OFF = "lift_off"
    #: The stance foot's force left the friction cone.
    SLIP = "slip"
    #: A foot's contact mode changed (air, stick, slide; the frictional contact model).
    CONTACT_MODE = "contact_mode"
    #: A joint was faster than its velocity limit.
    JOINT_SPEED = "joint_speed"
    #: The state became NaN or infinite.
    NON_FINITE = "non_finite"
    #: The simulated time limit was reached (a termination).
    TIME_LIMIT = "time_limit"
    #: The requested number of touchdowns was reached (a termination, not an event).
    STEPS_DONE = "steps_done"

    # The value, whatever the Python version (3.12 changed how mixed-in enums format).
    __str__ = str.__str__
    __format__ = str.__format__


#: Terminations that are not failures.
SUCCESSFUL_ENDS = (EventKind.STEPS_DONE, EventKind.TIME_LIMIT)

__all__ = ["EventKind", "SUCCESSFUL_ENDS"]
