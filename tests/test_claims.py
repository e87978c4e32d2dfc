"""crane_rl.report.claims: each verdict follows its stated criterion, on synthetic results of the
experiments."""

from __future__ import annotations

import math

import pytest

from crane_rl.report.claims import (
    VERDICTS,
    claims_markdown,
    judge_c1,
    judge_c2,
    judge_c3,
    judge_c5,
    judge_c6,
    judge_claims,
)


def test_every_claim_is_not_run_without_its_experiment() -> None:
    claims = judge_claims({})
    assert [c["id"] for c in claims] == ["C1", "C2", "C3", "C4", "C5", "C6"]
    assert all(c["verdict"] == "not run" for c in claims)
    assert all(c["criterion"] and c["paper"] for c in claims)


def _singularity(direct: float, dls: float, error: float = 1e-5) -> dict:
    return {
        "ik_singularity": {
            "damping": 0.05,
            "direct_max_speed_radps": [1.0, direct],
            "dls_max_speed_radps": [1.0, dls],
            "dls_final_error_m": error,
        }
    }


def test_c1_follows_its_threshold() -> None:
    assert judge_c1(_singularity(20.0, 4.7))["verdict"] == "reproduced"
    assert judge_c1(_singularity(20.0, 8.0))["verdict"] == "not reproduced"
    assert judge_c1(_singularity(20.0, 4.7, error=0.01))["verdict"] == "not reproduced"


@pytest.mark.parametrize(
    "violation, verdict", [(0.0, "reproduced"), (math.radians(0.5), "not reproduced"), (0.3, "refuted")]
)
def test_c2_follows_its_threshold(violation, verdict) -> None:
    results = {
        "ik_constraints": {
            "max_violation_rad": {"dls-phi": violation, "qp-daqp": 0.0},
            "final_knee_deg": {"dls-phi": 100.0 + math.degrees(violation)},
        }
    }
    assert judge_c2(results)["verdict"] == verdict


def _training(ratios: list[tuple[float, float]]) -> dict:
    paper = {1: 1.5, 2: 2.5, 3: 2.0, 4: 2.0}
    return {
        "training": {
            "convergence_definition": "d",
            "aggregate": {
                str(s): {"ratio": list(r), "paper_ratio": paper[s], "ddpg_censored": 0}
                for s, r in zip((1, 2, 3, 4), ratios, strict=True)
            },
        }
    }


@pytest.mark.parametrize(
    "ratios, verdict",
    [
        ([(1.5, 0.1), (2.2, 0.2), (1.7, 0.1), (2.0, 0.3)], "reproduced"),
        ([(1.4, 0.1), (1.0, 0.2), (1.0, 0.1), (1.1, 0.3)], "partly reproduced"),
        ([(0.5, 0.1), (0.6, 0.1), (0.7, 0.1), (0.5, 0.2)], "refuted"),
        ([(1.0, 0.2), (0.9, 0.2), (1.1, 0.3), (1.0, 0.1)], "not reproduced"),
    ],
)
def test_c3_follows_its_criterion(ratios, verdict) -> None:
    assert judge_c3(_training(ratios))["verdict"] == verdict


def _cell(hf: float, hfcddpg: float, sd: float = 0.01, walked: bool = True, misplaced=(0.0, 0.0)) -> dict:
    return {
        "hf": {"same_deg": [hf, sd], "all_walked": True, "misplaced_fraction": misplaced[0]},
        "hfcddpg": {"same_deg": [hfcddpg, sd], "all_walked": walked, "misplaced_fraction": misplaced[1]},
    }


@pytest.mark.parametrize(
    "pairs, verdict",
    [
        ([(0.3, 0.2), (0.4, 0.3)], "reproduced"),
        ([(0.3, 0.2), (0.3, 0.4)], "partly reproduced"),
        ([(0.2, 0.3), (0.2, 0.3)], "refuted"),
        ([(0.2, 0.205), (0.2, 0.3)], "not reproduced"),
    ],
)
def test_c5_follows_its_criterion(pairs, verdict) -> None:
    results = {"stairs": {"summary": {str(i): _cell(*p) for i, p in enumerate(pairs)}}}
    assert judge_c5(results)["verdict"] == verdict


def test_c5_leaves_out_and_lists_cells_not_walked() -> None:
    results = {"stones": {"summary": {"0.2": _cell(0.3, 0.2), "0.3": _cell(0.2, 0.9, walked=False)}}}
    claim = judge_c5(results)
    assert claim["verdict"] == "reproduced" and claim["measured"]["cells_not_walked"] == ["stones 0.3"]


@pytest.mark.parametrize(
    "misplaced, verdict",
    [((0.3, 0.02), "reproduced"), ((0.3, 0.2), "partly reproduced"), ((0.0, 0.0), "not reproduced")],
)
def test_c6_follows_its_criterion(misplaced, verdict) -> None:
    results = {"stones": {"summary": {"0.3": _cell(0.2, 0.2, misplaced=misplaced)}}}
    assert judge_c6(results)["verdict"] == verdict


def test_markdown_has_the_summary_table_and_a_quick_mode_note() -> None:
    claims = judge_claims(_singularity(20.0, 4.7))
    assert all(c["verdict"] in VERDICTS for c in claims)
    text = claims_markdown(claims, quick=True)
    assert text.startswith("| claim | paper | verdict | measured |")
    assert text.count("| **C") == 6 and "| **C1** " in text and "**reproduced**" in text
    assert "Quick mode" in text and "Quick mode" not in claims_markdown(claims, quick=False)


def test_c5_reports_the_foothold_step_error_beside_its_criterion() -> None:
    """The verdict stays SAME's; the summary adds how often HFCDDPG's foothold-step mean |e| is lower."""
    cells = {"0.2": _cell(0.2, 0.3), "0.3": _cell(0.2, 0.3)}
    cells["0.2"]["hf"]["mae_foothold_deg"], cells["0.2"]["hfcddpg"]["mae_foothold_deg"] = 3.0, 2.0
    cells["0.3"]["hf"]["mae_foothold_deg"], cells["0.3"]["hfcddpg"]["mae_foothold_deg"] = 2.0, 2.5
    claim = judge_c5({"stones": {"summary": cells}})
    assert claim["verdict"] == "refuted"
    assert claim["summary"].endswith("over the foothold steps alone its mean |e| is lower in 1/2 cells")
    assert "foothold steps" not in judge_c5({"stones": {"summary": {"0.2": _cell(0.2, 0.3)}}})["summary"]
