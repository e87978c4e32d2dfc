"""Every termination / event code has a text in words, and walks say why they stopped in words with the
code beside it (console, ``metrics.json``, the reproduction's report)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from crane_dynamics.events import IMPACT_PROBLEM_TEXT, REASON_TEXT, EventKind, reason_text


@pytest.mark.parametrize("kind", list(EventKind))
def test_every_code_has_a_text(kind) -> None:
    text = REASON_TEXT.get(kind)
    assert text and text != kind.value and "_" not in text, (kind, text)
    assert reason_text(kind) == f"{text} ({kind.value})"
    # The short form (a table cell) keeps the code too, and is no longer than the full one.
    short = reason_text(kind, short=True)
    assert short.endswith(f"({kind.value})") and len(short) <= len(reason_text(kind))


def test_every_impact_problem_has_a_text() -> None:
    """The names :mod:`crane_dynamics.impact` can append (read from its source, so a new check without a
    text fails here)."""
    source = (Path(__file__).parent.parent / "crane_dynamics" / "impact.py").read_text()
    names = set(re.findall(r'problems\.append\("(\w+)"\)', source))
    assert names and names <= set(IMPACT_PROBLEM_TEXT), names - set(IMPACT_PROBLEM_TEXT)


def test_a_detail_replaces_the_list_of_cases() -> None:
    assert reason_text("fall", "torso pitch 0.912 rad") == "the robot fell: torso pitch 0.912 rad (fall)"
    text = reason_text("invalid_impact", "pulling_impulse,no_liftoff")
    assert text == (
        "the touchdown was not physical: the ground would pull the landing foot down; the trailing foot "
        "would be pulled into the ground (invalid_impact: pulling_impulse,no_liftoff)"
    )
    assert reason_text("not_a_code") == "not_a_code"  # a newer file's code still prints


def test_a_slipping_walk_says_why_in_words_with_its_code() -> None:
    from crane_rl.walking.walks import WalkSpec, failure_reason, simulate_walk

    spec = WalkSpec(terrain="stairs", steps=3, contact_model="pinned", sim={"friction_mu": 0.05})
    m = simulate_walk(spec).metrics
    assert m["termination"] == "slip"  # the code stays as it was
    assert m["termination_text"].startswith("the stance foot would slip: ")
    assert m["termination_text"].endswith("(slip)") and "friction cone" in m["termination_text"]
    assert failure_reason(m) == m["termination_text"]
    # Metrics written before the text existed still get one.
    assert failure_reason({k: v for k, v in m.items() if k != "termination_text"}) == reason_text("slip")


def test_the_walk_table_cell_says_why_without_breaking_its_row() -> None:
    from crane_rl.experiments.walk_table import _walked

    m = {
        "success": False,
        "termination": "slip",
        "reached_terrain": True,
        "termination_text": "the stance foot would slip: |f_x| = 3.00 N > mu f_z = 2.00 N (slip)",
    }
    cell = _walked(m)
    assert cell.startswith("yes (the stance foot would slip") and cell.endswith("(slip))")
    assert "|" not in cell.replace("\\|", "")  # every pipe escaped: the markdown row keeps its columns


def test_the_walk_tables_start_noise_reaches_every_run(monkeypatch, capsys) -> None:
    """``crane walk-table --init-noise`` perturbs every run's start, seeded by its seed, and then runs
    every cell once per seed; without it the fixed cells run once (seed 0) and only the layouts vary."""
    from crane_rl.cli import main
    from crane_rl.experiments import walk_table
    from crane_rl.walking import walks

    specs = []

    def record(spec, *args, **kwargs):
        specs.append(spec)
        return walks.simulate_walk(walks.WalkSpec(terrain="flat", steps=1, backend=spec.backend))

    class InProcess:  # the pool's map, in this process, so the spy sees every run
        def __init__(self, *args, **kwargs):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def map(self, fn, items):
            return map(fn, items)

    monkeypatch.setattr(walk_table, "simulate_walk", record)
    monkeypatch.setattr(walk_table, "ProcessPoolExecutor", InProcess)
    base = ["walk-table", "--controllers", "hf", "--seeds", "3,4", "--steps", "1"]
    assert main([*base, "--init-noise", "0.02"]) == 0
    n_cells = len(walk_table.TERRAIN_LIST)
    assert len(specs) == 2 * n_cells  # every cell once per seed
    assert {s.init_noise_rad for s in specs} == {0.02}
    assert sorted(s.seed for s in specs if s.terrain == "stairs") == [3, 3, 3, 4, 4, 4]
    assert capsys.readouterr().out.count("| hf |") == len(specs)
    specs.clear()
    assert main(base) == 0
    assert len(specs) == n_cells + 1  # the fixed cells once, the random stones per seed
    assert {s.init_noise_rad for s in specs} == {0.0}
    assert sorted(s.seed for s in specs if s.terrain == "random-stones") == [3, 4]
