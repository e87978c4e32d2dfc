"""EventKind: an enum whose members are the plain strings results and files use."""

from __future__ import annotations

import json

from crane_dynamics.events import SUCCESSFUL_ENDS, EventKind
from crane_dynamics.gait import TimedGait, timed_gait_start
from crane_dynamics.model import default_crane
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import flat, make_terrain


def test_members_are_their_strings_everywhere():
    kind = EventKind.SLIP
    assert kind == "slip" and f"{kind}" == "slip" and str(kind) == "slip" and "x" + kind == "xslip"
    assert json.dumps({"termination": kind}) == '{"termination": "slip"}'
    assert EventKind("riser_hit") is EventKind.RISER_HIT
    assert set(SUCCESSFUL_ENDS) == {"steps_done", "time_limit"}


def test_the_simulator_reports_kinds():
    crane = default_crane()
    for terrain, steps in (
        (flat(), 3),
        (make_terrain("stairs", height_m=0.06, steps_up=3, steps_down=0), 10),
    ):
        sim = HybridSimulator(crane, terrain, SimConfig(max_time_s=6.0))
        result = sim.run(TimedGait(), timed_gait_start(sim), n_steps=steps)
        assert isinstance(result.termination, EventKind)
        assert all(isinstance(e.kind, EventKind) for e in result.events)
        assert result.fell == (result.termination not in SUCCESSFUL_ENDS)
    assert result.fell and result.events[-1].kind == result.termination  # the riser run fails
