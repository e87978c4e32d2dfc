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

#: Every :class:`EventKind` in words, for a reader who does not know the codes (console lines,
#: ``metrics.json``'s ``termination_text``, the reproduction's report); the code is printed beside it
#: (:func:`reason_text`). A text's head, before its colon, is its short form for a table cell.
REASON_TEXT: dict[str, str] = {
    EventKind.TOUCHDOWN: "a foot touched down",
    EventKind.FALL: "the robot fell: the torso pitched past its limit, the hip sank too low above the stance "
    "foot or a knee touched the ground",
    EventKind.MISSED_STONE: "the swing foot missed the stones and fell into a gap",
    EventKind.TOE_SCUFF: "the swing foot went into the ground before lifting off, or landed behind the "
    "stance foot",
    EventKind.RISER_HIT: "the swing foot hit a stair riser",
    EventKind.EDGE_HIT: "the swing foot hit the vertical face of a stone",
    EventKind.INVALID_IMPACT: "the touchdown was not physical: the ground would pull the landing foot, the "
    "landing foot would slip or the trailing foot would be pulled into the ground",
    EventKind.LIFT_OFF: "the stance foot would have to pull on the ground",
    EventKind.SLIP: "the stance foot would slip: its ground force left the friction cone",
    EventKind.CONTACT_MODE: "a foot's contact changed between in the air, sticking and sliding",
    EventKind.JOINT_SPEED: "a joint turned faster than its velocity limit",
    EventKind.NON_FINITE: "the simulation diverged: the state became NaN or infinite",
    EventKind.TIME_LIMIT: "the simulated time limit was reached",
    EventKind.STEPS_DONE: "all requested steps were walked",
}

#: The checks an impact can fail (``ImpactResult.problems`` of :mod:`crane_dynamics.impact`, the detail
#: of an ``invalid_impact`` event), in words.
IMPACT_PROBLEM_TEXT: dict[str, str] = {
    "pulling_impulse": "the ground would pull the landing foot down",
    "slip": "the landing foot's impulse left the friction cone",
    "no_liftoff": "the trailing foot would be pulled into the ground",
}


def reason_text(code: str, detail: str | None = None, short: bool = False) -> str:
    """A termination or event code in words, with the code beside it: ``"text (code)"``.

    Args:
        code: an :class:`EventKind` value (``"fall"``, ``"invalid_impact"``, ...); an unknown code is
            returned as it is (a newer file read by older code still prints something).
        detail: the event's own detail (e.g. ``"torso pitch 0.912 rad"``); added after the text when given.
            An ``invalid_impact``'s comma-separated problem names are put into words too.
        short: only the text's head, before its colon (``"the robot fell (fall)"``), for a table cell;
            ``detail`` is then left out.

    Returns:
        E.g. ``"the robot fell: torso pitch 0.912 rad (fall)"``.
    """
    code = str(code)
    text = REASON_TEXT.get(code)
    if text is None:
        return code if not detail else f"{code}: {detail}"
    if short:
        return f"{text.split(':')[0]} ({code})"
    if detail:
        if code == EventKind.INVALID_IMPACT:
            # The detail is the failed checks' names: say which of the three it was.
            names = [n for n in detail.split(",") if n]
            if names and all(n in IMPACT_PROBLEM_TEXT for n in names):
                text = "the touchdown was not physical: " + "; ".join(IMPACT_PROBLEM_TEXT[n] for n in names)
                return f"{text} ({code}: {detail})"
        # The detail says which case it was: the text's list of the cases (after its colon) goes.
        text = f"{text.split(':')[0]}: {detail}"
    return f"{text} ({code})"


__all__ = ["EventKind", "IMPACT_PROBLEM_TEXT", "REASON_TEXT", "SUCCESSFUL_ENDS", "reason_text"]
