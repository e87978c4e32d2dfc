"""Verdicts on the paper's six claims, computed from the reproduction's results.

Each claim has the paper's statement and figure / table, a criterion fixed here before any number is
seen, what we measured (with the seed spread where there are seeds) and one verdict:

* ``reproduced``: the criterion holds;
* ``partly reproduced``: it holds in some cells / states, not all;
* ``not reproduced``: it does not hold, but the measurement does not contradict the claim beyond its
  spread (or the effect is absent because its premise is absent);
* ``refuted``: the measurement contradicts the claim beyond its spread (the method does the opposite);
* ``not run``: the experiment the claim needs is not in this report (``crane reproduce --only``).

A quick-mode report carries quick-mode verdicts (small budgets, fewer seeds); ``crane reproduce --out DIR``
(without ``--quick``) gives the full budgets' verdicts.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from crane_rl.report.paper import PAPER_RATIOS

VERDICTS = ("reproduced", "partly reproduced", "not reproduced", "refuted", "not run")


def _claim(cid: str, title: str, source: str, paper: dict, criterion: str) -> dict:
    return {"id": cid, "claim": title, "source": source, "paper": paper, "criterion": criterion}


def _not_run(claim: dict, experiments: str) -> dict:
    return {**claim, "verdict": "not run", "measured": {"missing": experiments}, "summary": "not run"}


def judge_c1(results: dict) -> dict:
    claim = _claim(
        "C1",
        "Damped least squares removes the joint-velocity spike of the direct inverse at the straight knee",
        "Fig. 3–4",
        {"statement": "DLS keeps the joint speeds bounded near the singularity where the inverse spikes"},
        "reproduced if the DLS peak knee speed is at most 1/3 of the direct inverse's and DLS still ends "
        "within 1 mm of the target",
    )
    r = results.get("ik_singularity")
    if r is None:
        return _not_run(claim, "ik_singularity")
    direct, dls = r["direct_max_speed_radps"][1], r["dls_max_speed_radps"][1]
    holds = dls <= direct / 3.0 and r["dls_final_error_m"] <= 1e-3
    return {
        **claim,
        "measured": {
            "direct_peak_knee_speed_radps": direct,
            "dls_peak_knee_speed_radps": dls,
            "dls_final_error_m": r["dls_final_error_m"],
            "damping": r["damping"],
        },
        "verdict": "reproduced" if holds else "not reproduced",
        "summary": f"peak knee speed {direct:.1f} → {dls:.1f} rad/s (λ = {r['damping']}), final error "
        f"{r['dls_final_error_m'] * 1e3:.2f} mm",
    }


def judge_c2(results: dict) -> dict:
    claim = _claim(
        "C2",
        "The Φ(q) term of the constrained DLS keeps the joints inside their limits",
        "Fig. 5–6, eq. 10",
        {"statement": "with Φ(q) the knee stays below its 100° limit on a target that needs 115°"},
        "reproduced if eq. 10 as written (dls-phi) ends within 1e-6 rad of the limits; refuted if it "
        "crosses them by more than 1°",
    )
    r = results.get("ik_constraints")
    if r is None:
        return _not_run(claim, "ik_constraints")
    violation = r["max_violation_rad"]["dls-phi"]
    held_by = sorted(m for m, v in r["max_violation_rad"].items() if v <= 1e-6)
    if violation <= 1e-6:
        verdict = "reproduced"
    elif violation > math.radians(1.0):
        verdict = "refuted"
    else:
        verdict = "not reproduced"
    final = r["final_knee_deg"]["dls-phi"]
    limit = r.get("limit_deg")
    # The largest excursion happens mid-run, not at the end: each number is named, so the peak's excess
    # (violation) is not read against the final angle.
    if violation <= 1e-6:
        crossing = f"dls-phi (eq. 10 as written) stays inside the limit: final knee angle {final:.1f}°"
    elif limit is not None:
        crossing = (
            f"dls-phi (eq. 10 as written) does not hold the {limit:.0f}° knee limit: largest excursion "
            f"{math.degrees(violation):.1f}° past it (knee at {limit + math.degrees(violation):.1f}°), final "
            f"knee angle {final:.1f}° ({final - limit:.1f}° past it)"
        )
    else:
        crossing = (
            f"dls-phi (eq. 10 as written): largest excursion past the limit {math.degrees(violation):.1f}°, "
            f"final knee angle {final:.1f}°"
        )
    return {
        **claim,
        "measured": {
            "dls_phi_max_violation_rad": violation,
            "dls_phi_final_knee_deg": final,
            "methods_that_hold_the_limit": held_by,
        },
        "verdict": verdict,
        "summary": f"{crossing}; the methods that hold it: {', '.join(held_by) or 'none'}",
    }


def _training(results: dict) -> dict | None:
    r = results.get("training")
    return None if r is None else r["aggregate"]


def judge_c3(results: dict) -> dict:
    claim = _claim(
        "C3",
        "CDDPG converges 1.5 / 2.5 / 2 / 2 times faster than DDPG (training states 1–4)",
        "Fig. 7",
        {"ratio_ddpg_over_cddpg": {str(k): v for k, v in PAPER_RATIOS.items()}},
        "per state, the mean over seeds of DDPG's / CDDPG's steps to converge: reproduced if every state's "
        "ratio reaches 80 % of the paper's; partly reproduced if CDDPG is faster (ratio > 1 beyond one SD) "
        "in at least one state; refuted if DDPG is faster beyond one SD in every state; else not reproduced",
    )
    agg = _training(results)
    if agg is None:
        return _not_run(claim, "training")
    measured, reach, faster, slower = {}, 0, 0, 0
    for state, row in sorted(agg.items()):
        mean, sd = row["ratio"]
        measured[str(state)] = {
            "ratio": [mean, sd],
            "ddpg_never_converged": row.get("ddpg_censored", 0),
            "n_seeds": row.get("n_seeds"),
            "plateau_ratio": row.get("plateau_ratio"),
        }
        reach += mean >= 0.8 * row["paper_ratio"]
        faster += mean - sd > 1.0
        slower += mean + sd < 1.0
    n = len(agg)
    if reach == n:
        verdict = "reproduced"
    elif faster:
        verdict = "partly reproduced"
    elif slower == n:
        verdict = "refuted"
    else:
        verdict = "not reproduced"
    ratios = ", ".join(f"{m['ratio'][0]:.2f} ± {m['ratio'][1]:.2f}" for m in measured.values())
    censored = sum(m["ddpg_never_converged"] or 0 for m in measured.values())
    runs = sum(m["n_seeds"] or 0 for m in measured.values())
    plateau = [m["plateau_ratio"][0] for m in measured.values() if m.get("plateau_ratio")]
    caveat = (
        f"; DDPG never converged in {censored} of {runs} runs (counted with their whole budget, so the "
        "ratio is a lower bound)"
        if censored
        else ""
    ) + (f"; to each run's own plateau instead: {min(plateau):.2f}–{max(plateau):.2f}" if plateau else "")
    faster_to_plateau = [p for p in plateau if p < 1.0]
    reading = (
        "Converged, for this criterion, means a run's 10-episode average return reached 0.9 of the optimal "
        "policy's return from the same start and stayed there to the end of training (Fig. 7, bottom row: "
        "the dashed line and a tick per run). It is not the moment a curve flattens: "
        + (
            f"DDPG's mean curve flattens first, at a lower level, so to each run's own plateau DDPG is the "
            f"faster one in {len(faster_to_plateau)} of {len(plateau)} states (ratio "
            f"{min(plateau):.2f}–{max(plateau):.2f}, below 1), while to the 0.9 level CDDPG is; the paper's "
            '"achieves the maximum reward value more rapidly" can be read either way.'
            if faster_to_plateau
            else "here each run's own plateau gives the same order."
            if plateau
            else "the plateau ratios are not in these results."
        )
    )
    return {
        **claim,
        "measured": {
            "per_state": measured,
            "convergence_definition": results["training"].get("convergence_definition"),
        },
        "verdict": verdict,
        "summary": f"ratios {ratios} (paper 1.5, 2.5, 2, 2); {reach}/{n} states reach 80 % of the paper's"
        + caveat,
        "reading": reading,
    }


def judge_c4(results: dict) -> dict:
    claim = _claim(
        "C4",
        "CDDPG reaches a higher reward than DDPG, with no constraint violations",
        "Fig. 7–9",
        {"statement": "higher reward, zero violations during training for CDDPG"},
        "per state: CDDPG's mean max reward ≥ DDPG's and zero CDDPG violations over all seeds; reproduced "
        "if both hold in every state, partly reproduced if in some",
    )
    agg = _training(results)
    if agg is None:
        return _not_run(claim, "training")
    measured, good = {}, 0
    for state, row in sorted(agg.items()):
        c, d = row["cddpg_max_reward"][0], row["ddpg_max_reward"][0]
        viol_c, viol_d = sum(row["cddpg_violations"]), sum(row["ddpg_violations"])
        measured[str(state)] = {
            "cddpg_max_reward": c,
            "ddpg_max_reward": d,
            "cddpg_violations": viol_c,
            "ddpg_violations": viol_d,
        }
        good += c >= d and viol_c == 0
    n = len(agg)
    verdict = "reproduced" if good == n else "partly reproduced" if good else "not reproduced"
    total_c = sum(m["cddpg_violations"] for m in measured.values())
    total_d = sum(m["ddpg_violations"] for m in measured.values())
    return {
        **claim,
        "measured": {"per_state": measured},
        "verdict": verdict,
        "summary": f"holds in {good}/{n} states; violations CDDPG {total_c}, DDPG {total_d}",
        "reading": "A violation: a training step whose action would take the joint-angle deviation out of "
        "its limits (the environment clips it and counts it); the constraint-violation figure of §4.2 draws "
        "every run's count over training, and Fig. 8 / 9 the states each trained policy passes through.",
    }


def _walking_cells(results: dict, names: tuple[str, ...]) -> list[tuple[str, str, dict]]:
    cells = []
    for name in names:
        r = results.get(name)
        if r is None:
            continue
        for value, by_controller in r["summary"].items():
            cells.append((name, value, by_controller))
    return cells


def judge_c5(results: dict) -> dict:
    claim = _claim(
        "C5",
        "HFCDDPG lowers the joint tracking error (SAME) of HF on stairs and stepping stones",
        "Tables 3–4",
        {"statement": "HFCDDPG's SAME below HF's in every cell of Tables 3 and 4"},
        "over the cells where HF and HFCDDPG walked all runs: reproduced if HFCDDPG's mean SAME is lower "
        "in every such cell, partly reproduced if in some, refuted if higher in every one by more than the "
        "seed SD of the difference's larger side, else not reproduced; cells without such walks are listed",
    )
    cells = _walking_cells(results, ("stairs", "stones"))
    if not cells:
        return _not_run(claim, "stairs, stones")
    lower = higher_beyond_sd = compared = 0
    measured, skipped = {}, []
    for name, value, c in cells:
        hf, hc = c.get("hf"), c.get("hfcddpg")
        key = f"{name} {value}"
        if not (hf and hc and hf.get("all_walked") and hc.get("all_walked")):
            skipped.append(key)
            continue
        compared += 1
        (s_hf, sd_hf), (s_hc, sd_hc) = hf["same_deg"], hc["same_deg"]
        measured[key] = {"hf_same_deg": [s_hf, sd_hf], "hfcddpg_same_deg": [s_hc, sd_hc]}
        lower += s_hc < s_hf
        higher_beyond_sd += s_hc - s_hf > max(sd_hf, sd_hc)
    if compared == 0:
        verdict = "not reproduced"
    elif lower == compared:
        verdict = "reproduced"
    elif lower:
        verdict = "partly reproduced"
    elif higher_beyond_sd == compared:
        verdict = "refuted"
    else:
        verdict = "not reproduced"
    # Not the criterion, reported beside it: the error's magnitude over the foothold steps alone (where the
    # corrector acts; SAME's signed means can cancel between the start-up and the foothold steps).
    magnitude = [
        (c["hf"]["mae_foothold_deg"], c["hfcddpg"]["mae_foothold_deg"])
        for _, _, c in cells
        if c.get("hf", {}).get("mae_foothold_deg") is not None
        and c.get("hfcddpg", {}).get("mae_foothold_deg") is not None
    ]
    aside = (
        f"; over the foothold steps alone its mean |e| is lower in {sum(h > x for h, x in magnitude)}/"
        f"{len(magnitude)} cells"
        if magnitude
        else ""
    )
    return {
        **claim,
        "measured": {
            "cells": measured,
            "cells_not_walked": skipped,
            "foothold_step_mae_deg": [{"hf": h, "hfcddpg": x} for h, x in magnitude],
        },
        "verdict": verdict,
        "summary": f"HFCDDPG lower in {lower}/{compared} walked cells, higher beyond the seed SD in "
        f"{higher_beyond_sd}; not walked by both: {', '.join(skipped) or 'none'}" + aside,
    }


def judge_c6(results: dict) -> dict:
    claim = _claim(
        "C6",
        "HF misplaces about 30 % of footholds on stepping stones; HFCDDPG almost none",
        "Fig. 14–16",
        {"hf_misplaced_fraction": 0.30, "hfcddpg_misplaced_fraction": 0.0},
        "misplaced = touchdown more than 2 cm from the target or off the support, over every stepping-stone "
        "cell (uniform and non-uniform): reproduced if HF misplaces ≥ 15 % and HFCDDPG ≤ 5 %; partly "
        "reproduced if HFCDDPG misplaces less than HF; not reproduced if HF already misplaces < 15 % (the "
        "premise is absent) or HFCDDPG does not do better",
    )
    cells = _walking_cells(results, ("stones", "random_stones"))
    if not cells:
        return _not_run(claim, "stones, random_stones")

    def mean_fraction(controller: str) -> float | None:
        values = [c[controller]["misplaced_fraction"] for _, _, c in cells if c.get(controller)]
        values = [v for v in values if v is not None]
        return sum(values) / len(values) if values else None

    hf, hc = mean_fraction("hf"), mean_fraction("hfcddpg")
    if hf is None or hc is None:
        verdict = "not reproduced"
    elif hf >= 0.15 and hc <= 0.05:
        verdict = "reproduced"
    elif hc < hf:
        verdict = "partly reproduced"
    else:
        verdict = "not reproduced"
    cl = mean_fraction("hfcddpg-cl")
    return {
        **claim,
        "measured": {
            "hf_misplaced_fraction": hf,
            "hfcddpg_misplaced_fraction": hc,
            "hfcddpg_cl_misplaced_fraction": cl,
            "cells": [f"{name} {value}" for name, value, _ in cells],
        },
        "verdict": verdict,
        "reading": "Each stepping-stone section's per-step foothold error figure shows every step of every "
        'seed and controller against the ±2 cm band that decides "misplaced".',
        "summary": "misplaced HF "
        + ", ".join(
            f"{label} {'n/a' if v is None else f'{v:.0%}'}"
            for label, v in (("", hf), ("HFCDDPG", hc), ("HFCDDPG-CL", cl))
        ).lstrip(" ,")
        + f" over {len(cells)} cells",
    }


JUDGES: tuple[Callable[[dict], dict], ...] = (judge_c1, judge_c2, judge_c3, judge_c4, judge_c5, judge_c6)


def judge_claims(results: dict[str, dict]) -> list[dict]:
    """The six verdicts from ``{experiment name: its results dict}`` (``results.json`` without claims)."""
    return [judge(results) for judge in JUDGES]


def claims_markdown(claims: list[dict], quick: bool) -> str:
    """The report's verdict table and one short section per claim."""
    lines = [
        "| claim | paper | verdict | measured |",
        "|---|---|---|---|",
    ]
    for c in claims:
        summary = c["summary"].replace("|", "\\|")  # "mean |e|" would split the row's cell
        lines.append(f"| **{c['id']}** {c['claim']} | {c['source']} | **{c['verdict']}** | {summary} |")
    if quick:
        lines += [
            "",
            "*Quick mode: verdicts from small budgets (fewer seeds, shorter walks and trainings); "
            "`crane reproduce --out DIR` without `--quick` runs the full budgets for the reproduction's "
            "verdicts.*",
        ]
    lines.append("")
    for c in claims:
        lines += [f"### {c['id']}: {c['claim']} ({c['source']})", "", f"Criterion: {c['criterion']}.", ""]
        lines += [f"Verdict: **{c['verdict']}** — {c['summary']}.", ""]
        if c.get("reading"):
            lines += [f"How to read it: {c['reading']}", ""]
    return "\n".join(lines)


__all__ = ["JUDGES", "VERDICTS", "claims_markdown", "judge_claims"]
