"""``crane reproduce``: report and results written, resume skips finished experiments, bad input exits 2."""

from __future__ import annotations

import errno
import importlib.util
import json
import os

import matplotlib.pyplot as plt
import pytest

import crane_rl.experiments.reproduce as rep
import crane_rl.report.sections as sections
from crane_rl.cli import main
from crane_rl.experiments.executors import SerialExecutor
from crane_rl.report.paper import PAPER_SAME

FAST = ["ik_singularity", "ik_constraints"]


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "report"
    rep.reproduce(out, quick=True, executor=SerialExecutor(), only=FAST, progress=False)
    return out


def test_report_and_results_written(report_dir):
    report = (report_dir / "REPORT.md").read_text()
    assert (
        "§4.1 (1) IK near the singularity" in report and "§4.1 (2) IK with joint-angle constraints" in report
    )
    assert "| qp-daqp |" in report
    results = json.loads((report_dir / "results.json").read_text())
    assert set(results) == {"claims", *FAST}
    # The six verdicts, judged on what ran (here the IK experiments: C1 and C2; the others not run).
    verdicts = {c["id"]: c["verdict"] for c in results["claims"]}
    assert verdicts == {
        "C1": "reproduced",
        "C2": "refuted",
        "C3": "not run",
        "C4": "not run",
        "C5": "not run",
        "C6": "not run",
    }
    assert "## Verdicts on the paper's claims" in report and "| **C2**" in report
    # The numbers behind the tables: the QP holds the 100° limit, plain DLS does not.
    assert results["ik_constraints"]["max_violation_rad"]["qp-daqp"] <= 1e-9
    assert results["ik_constraints"]["max_violation_rad"]["dls"] > 0.1
    for exp in FAST:
        assert (report_dir / "results" / f"{exp}.json").is_file()
    assert (report_dir / "figures" / "fig3_4_singularity.png").stat().st_size > 1000


def test_resume_skips_finished_experiments(report_dir, monkeypatch):
    def must_not_run(ctx):
        raise AssertionError("a finished experiment was run again")

    experiments = [rep.Experiment(e.name, must_not_run) if e.name in FAST else e for e in rep.EXPERIMENTS]
    monkeypatch.setattr(rep, "EXPERIMENTS", experiments)
    rep.reproduce(report_dir, quick=True, executor=SerialExecutor(), only=FAST, progress=False)
    assert "IK near the singularity" in (report_dir / "REPORT.md").read_text()


def test_a_partial_rerun_reports_every_result_on_disk(report_dir):
    """--only over a finished report: the report still holds the verdicts and sections of the
    experiments this call left out (their result files are in results/)."""
    rep.reproduce(report_dir, quick=True, executor=SerialExecutor(), only=FAST[:1], progress=False)
    results = json.loads((report_dir / "results.json").read_text())
    assert set(results) == {"claims", *FAST}
    verdicts = {c["id"]: c["verdict"] for c in results["claims"]}
    assert verdicts["C1"] == "reproduced" and verdicts["C2"] == "refuted"
    assert "§4.1 (2) IK with joint-angle constraints" in (report_dir / "REPORT.md").read_text()


def test_a_full_disk_is_one_line_naming_the_file(tmp_path, capsys, monkeypatch):
    def disk_full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", disk_full)  # every atomic write flushes its file with fsync
    out = tmp_path / "report"
    args = ["reproduce", "--quick", "--executor", "serial", "--only", "ik_singularity", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if not line.startswith("reproduce: ")]  # its log
    assert len(lines) == 1 and "No space left on device" in lines[0] and "Traceback" not in err, err
    assert str(out / "figures" / "fig3_4_singularity.png") in lines[0], lines
    assert not list(out.rglob("*.tmp"))


def test_a_rerun_experiment_removes_its_earlier_figures_only(tmp_path, monkeypatch):
    drawn = iter(["first", "second"])

    def draw(ctx):
        return {"figure": ctx.save_figure(plt.figure(), next(drawn))}

    monkeypatch.setattr(rep, "EXPERIMENTS", [rep.Experiment("ik_singularity", draw)])
    monkeypatch.setattr(rep, "write_report", lambda out, quick, collected: None)
    out = tmp_path / "report"
    rep.reproduce(out, quick=True, executor=SerialExecutor(), progress=False)
    (out / "figures" / "mine.png").write_bytes(b"")
    rep.reproduce(out, quick=False, executor=SerialExecutor(), progress=False)  # another mode: runs again
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["mine.png", "second.png"]


def test_corrupt_or_other_mode_result_is_recomputed(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    (out / "results").mkdir()
    (out / "results" / "ik_singularity.json").write_text("{ not json")
    rep.reproduce(out, quick=True, executor=SerialExecutor(), only=["ik_singularity"], progress=False)
    payload = json.loads((out / "results" / "ik_singularity.json").read_text())
    assert payload["quick"] is True and payload["version"] == rep.RESULT_VERSION
    # A full-mode request does not reuse the quick result.
    assert rep._load(out / "results" / "ik_singularity.json", quick=False) is None


@pytest.mark.parametrize(
    "args",
    [
        ["reproduce", "--out", "/nonexistent-parent/report"],
        ["reproduce", "--out", "x", "--only", "nonsense"],
        ["reproduce", "--out", "x", "--executor", "dask"],
        ["reproduce", "--out", "x", "--workers", "0"],
    ],
)
def test_bad_arguments_exit_2(args, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        code = main(args)
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0]


def _cell(same: float, walked: bool = True) -> dict:
    joints = {j: [0.1, 0.2] for j in ("q1", "q2", "q3", "q4")}
    return {
        "n_runs": 2,
        "all_walked": walked,
        "same_deg": [same, 0.01],
        "same_rad": same / 57.3,
        "misplaced_fraction": 0.25,
        "foothold_mean_abs_error_m": 0.012,
        "joint_mean_deg": joints,
    }


def test_walk_table_compares_all_three_controllers():
    r = {
        "terrain": "stones",
        "seeds": [0, 1],
        "steps": 12,
        "init_noise_rad": 0.01,
        "summary": {
            "0.2": {"hf": _cell(1.0), "hfcddpg": _cell(0.8), "hfcddpg-cl": _cell(1.2, walked=False)},
            "0.3": {"hf": _cell(1.0), "hfcddpg": _cell(1.1), "hfcddpg-cl": _cell(0.9)},
        },
    }
    text = sections.report_walk_table(r, PAPER_SAME["stones"], "step length [m]")
    main_table = text.split("Per joint, ours")[0]
    for ctrl in ("| HF |", "| HFCDDPG |", "| HFCDDPG-CL |"):
        assert main_table.count(ctrl) == 2, ctrl
    compared = "cells both walked in every run; it walked every run in"
    assert f"HFCDDPG: lower SAME than HF in 1 of the 2 {compared} 2 of 2" in text
    # The cell HFCDDPG-CL fell in is not compared (its SAME is over a shorter walk).
    assert f"HFCDDPG-CL: lower SAME than HF in 1 of the 1 {compared} 1 of 2 cells (not compared: 1)" in text
    assert "**no**" in text  # the cell HFCDDPG-CL did not walk
    # The paper's per-joint ME ± SD beside ours, its SAME recomputed from them (0.0780 + 0.0036 + 0.0814 +
    # 0.0763 for HF on 0.2 m stones), and the reading of its unit.
    assert "Per joint, ours [deg] / the paper's" in text and "Reading of the paper's unit:** degrees" in text
    assert "| 0.2 | HF | +0.100 ± 0.200 / -0.0780 ± 0.0879" in text and "1.000 / 0.2393 |" in text


def test_a_walking_table_is_recomputed_for_another_policy(tmp_path):
    path = tmp_path / "stairs.json"
    payload = {"version": rep.RESULT_VERSION, "quick": True, "residual_policy": "a/policy.pt", "results": {}}
    path.write_text(json.dumps(payload))
    assert rep._load(path, True, "a/policy.pt") is not None
    assert rep._load(path, True, "b/policy.pt") is None
    assert rep._load(path, True, None) is None


def test_reproduce_rejects_a_bad_policy_before_running(tmp_path, capsys):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"junk")
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--policy", str(bad)]) == 2
    assert "not a readable" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_a_cell_nobody_walks_is_not_counted_as_a_lower_same():
    """Stairs 0.03 m where neither HF nor HFCDDPG walks every run: its SAME (over shorter, different walks)
    is lower for HFCDDPG, but the summary compares only the cells both walked."""
    r = {
        "terrain": "stairs",
        "seeds": [0, 1],
        "steps": 12,
        "init_noise_rad": 0.01,
        "summary": {
            "0.01": {"hf": _cell(1.0), "hfcddpg": _cell(1.1)},
            "0.03": {"hf": _cell(1.0, walked=False), "hfcddpg": _cell(0.5, walked=False)},
        },
    }
    text = sections.report_walk_table(r, PAPER_SAME["stairs"], "stair height [m]")
    assert (
        "HFCDDPG: lower SAME than HF in 0 of the 1 cells both walked in every run; it walked every run in 1 "
        "of 2 cells (not compared: 1, of which neither walked every run: 1)" in text
    ), text


def test_walk_table_reports_the_contact_of_its_runs():
    def cell(physical: int, min_force: float) -> dict:
        return {**_cell(1.0), "physical_runs": physical, "min_normal_force_n": min_force}

    r = {
        "terrain": "stairs",
        "seeds": [0, 1],
        "steps": 12,
        "init_noise_rad": 0.01,
        "summary": {"0.01": {"hf": cell(0, -740.0), "hfcddpg": cell(1, 12.0), "hfcddpg-cl": cell(2, 30.0)}},
    }
    text = sections.report_walk_table(r, PAPER_SAME["stairs"], "riser [m]")
    assert "**Contact: 3 of 6 runs physical**" in text and "smallest normal force -740 N" in text
    assert "pulls on the ground" in text
    for c in r["summary"]["0.01"].values():
        c["physical_runs"] = 2
    assert "pulls on the ground" not in sections.report_walk_table(r, PAPER_SAME["stairs"], "riser [m]")
    legacy = {**r, "summary": {"0.01": {"hf": _cell(1.0)}}}
    assert "Contact not measured" in sections.report_walk_table(legacy, PAPER_SAME["stairs"], "riser [m]")
    # Runs the simulator stopped at their first violation: said so, and the walked column says how they ended.
    stopped = {**r, "physics_checks": "stop"}
    hf = stopped["summary"]["0.01"]["hf"]
    hf.update(all_walked=False, walked_runs=1, terminations={"invalid_impact": 1})
    text = sections.report_walk_table(stopped, PAPER_SAME["stairs"], "riser [m]")
    assert "ended each run at its first pull, slip or over-speed" in text
    assert "pulls on the ground" not in text
    assert "**no** (1/2 walked; 1 × the touchdown was not physical (invalid_impact))" in text


def test_foothold_figures_put_hf_beside_hfcddpg_on_the_same_seed(tmp_path):
    from crane_rl.experiments.executors import SerialExecutor

    ctx = rep.Context(out=tmp_path, quick=True, executor=SerialExecutor())
    run = {
        "seed": 0,
        "success": False,
        "steps": 5,
        "termination": "slip",
        "misplaced_fraction": 0.0,
        "footholds": {"target_xz": [[1.5, 0.0], [1.8, 0.0]], "achieved_xz": [[1.51, 0.0], [None, None]]},
    }
    cells = {
        "0.3": {"hf": [run], "hfcddpg": [dict(run, success=True)], "hfcddpg-cl": [dict(run, footholds=None)]}
    }
    paths = rep.foothold_figures(ctx, "stones", "step_length_m", cells, 0)
    assert paths == ["figures/footholds_stones_0.3.png"]
    assert (tmp_path / paths[0]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_cached_table_is_recomputed_when_the_policy_file_changes(tmp_path, monkeypatch):
    """The shipped HFCDDPG-CL policy is named by its path (None) and its bytes: retraining it invalidates
    the walking tables cached with the old one."""
    import shutil

    import crane_rl.walking.residual as residual

    shipped = tmp_path / "residual_policy.pt"
    shutil.copy(residual.DEFAULT_RESIDUAL_POLICY, shipped)
    monkeypatch.setattr(residual, "DEFAULT_RESIDUAL_POLICY", shipped)
    before = rep.policy_identity(None)
    result = tmp_path / "stairs.json"
    payload = {"version": rep.RESULT_VERSION, "quick": True, "residual_policy": before, "results": {}}
    result.write_text(json.dumps(payload))
    assert rep._load(result, True, rep.policy_identity(None)) is not None
    shipped.write_bytes(shipped.read_bytes() + b"\0")  # another policy file at the same path
    assert rep.policy_identity(None)["path"] is None and rep.policy_identity(None) != before
    assert rep._load(result, True, rep.policy_identity(None)) is None


# --------------------------------------------------------------------------------------------------
# crane against MuJoCo


def _record(success: bool, steps: int, touchdowns: list[float], floors: list[float], air: dict) -> dict:
    """An engine's record of one walk (as :func:`cross_engine.engine_record` writes it), by hand."""
    stances = [
        {
            "after_touchdown": k,
            "t0_s": 0.4 * k,
            "t1_s": 0.4 * k + 0.39,
            "min_normal_force_n": floor,
            "max_friction_ratio": 0.5 + 0.01 * k,
            "ratio_force_n": 40.0 + k,
            "slid_mm": 2.0 * air.get(k, 0.0),
            "air_ms": air.get(k, 0.0),
        }
        for k, floor in enumerate(floors)
    ]
    return {
        "success": success,
        "steps": steps,
        "termination": "steps_done" if success else "fall",
        "reason": None if success else "the robot fell: hip 0.349 m above the stance foot (fall)",
        "physical": success,
        "mean_speed_mps": 0.6 if success else 0.5,
        "step_length_m": 0.30 if success else 0.29,
        "foothold_mean_abs_error_m": 0.007,
        "misplaced_fraction": 0.0,
        "min_normal_force_n": min(floors),
        "max_friction_ratio": 0.7,
        "torque_reversal_share": 0.001,
        "touchdown_x_m": touchdowns,
        "stances": stances,
    }


def _cross_engine_results(pairs: list[tuple[dict, dict]]) -> dict:
    from crane_rl.experiments.cross_engine import DIVERGENCE_M, compare_runs

    runs = [
        {
            "terrain": "stairs",
            "parameter": "height_m",
            "value": 0.03,
            "controller": "hf",
            "seed": seed,
            "crane": crane,
            "mujoco": mujoco,
            "comparison": compare_runs(crane, mujoco),
        }
        for seed, (crane, mujoco) in enumerate(pairs)
    ]
    return {
        "quick": True,
        "steps": [12],
        "controllers": ["hf"],
        "init_noise_rad": 0.01,
        "friction_mu": 0.8,
        "contact_model": "frictional",
        "mujoco": {
            "timestep_s": 5e-4,
            "integrator": "implicitfast",
            "cone": "elliptic",
            "solref_timeconst_s": 0.001,
            "solref_dampratio": 2.0,
        },
        "divergence_m": DIVERGENCE_M,
        "summary": rep.cross_engine_summary(runs),
        "cells": rep.cross_engine_cells(runs),
        "runs": runs,
    }


def test_the_cross_engine_section_explains_a_disagreement_from_the_runs_data():
    """crane walks, MuJoCo falls after touchdown 4: the section says so, with the touchdown where the
    footholds part and the stance figures of both runs, every one computed from the records."""
    walked = [1.0, 1.3, 1.6, 1.9, 2.2, 2.5]
    crane = _record(True, 6, walked, [60.0, 9.0, 5.0, 23.2, 14.0, 5.0, 48.0], {})
    mujoco = _record(False, 4, [1.0, 1.3, 1.6, 1.93], [3.0, 11.0, 0.0, 0.0, 0.0], {2: 4.0, 3: 53.0, 4: 241.0})
    twin = _record(True, 6, [x + 0.004 for x in walked], [60.0] * 7, {})
    r = _cross_engine_results([(crane, mujoco), (crane, twin)])
    text = sections.report_cross_engine(r)
    assert "Of 2 runs, both engines walk all the steps in 1, only crane in 1" in text
    assert "| stairs, riser 0.03 m | HF | 2 | yes | **1/2** |" in text
    head = "**stairs, riser 0.03 m, HF, seed 0** — crane walked all 6 steps; MuJoCo stopped after 4 of"
    assert head in text
    # 1.9 against 1.93: the footholds part at touchdown 4, MuJoCo's 3 cm ahead.
    assert "up to touchdown 3; at touchdown 4 MuJoCo's foot lands 3.0 cm ahead of crane's" in text
    # The stance MuJoCo stopped in (after touchdown 4), as both runs saw it.
    assert "(after touchdown 4), crane / MuJoCo: stance foot's smallest normal force 14.0 / 0.0 N" in text
    assert "in the air 0 / 241 ms" in text
    assert "MuJoCo's stance foot first left the ground in the stance after touchdown 2 (4 ms" in text
    assert "where crane's smallest normal force was 5.0 N" in text
    assert "crane 5.0–23.2 N, MuJoCo 0.0–11.0 N" in text
    # The run both walk: within 1 cm throughout, and not listed as a disagreement.
    assert "seed 1**" not in text and "within 1 cm of each other at every step in 1 of 1 runs" in text
    assert "### Where neither engine walks" not in text


def test_the_footholds_part_where_one_run_did_not_land():
    from crane_rl.experiments.cross_engine import divergence

    a = {"touchdown_x_m": [1.0, 1.3, 1.6]}
    assert divergence(a, {"touchdown_x_m": [1.0, 1.305]})["touchdown"] == 3
    same = divergence(a, {"touchdown_x_m": [1.0, 1.3, 1.6]})
    assert same["touchdown"] is None and same["compared"] == 3 and same["largest_m"] == 0.0


def test_the_cross_engine_check_is_one_line_without_mujoco(tmp_path, monkeypatch):
    import crane_rl.experiments.cross_engine as cross_engine

    why = 'engine mujoco needs the mujoco package, which is not installed: pip install -e ".[test]"'
    monkeypatch.setattr(cross_engine, "mujoco_missing", lambda: why)
    out = tmp_path / "report"
    rep.reproduce(out, quick=True, executor=SerialExecutor(), only=["cross_engine"], progress=False)
    report = (out / "REPORT.md").read_text()
    section = report.split("## Crane against MuJoCo: the walking runs in a second engine\n\n")[1]
    assert section.split("\n")[0] == f"Skipped: {why}." and section.split("\n")[1] == ""
    # Once mujoco is there, the skipped result is run again; a finished one is kept.
    (exp,) = [e for e in rep.EXPERIMENTS if e.name == "cross_engine"]
    payload = json.loads((out / "results" / "cross_engine.json").read_text())
    assert rep._skipped_but_runnable(exp, payload) is (importlib.util.find_spec("mujoco") is not None)
    assert not rep._skipped_but_runnable(rep.Experiment("x", exp.run, needs="no_such_module_here"), payload)
    assert not rep._skipped_but_runnable(exp, {"results": {"runs": []}})


def test_the_cross_engine_check_walks_in_both_engines(tmp_path, monkeypatch):
    """One very short walk (flat, HF, 4 steps) in crane and MuJoCo: the same walk, kept on a rerun."""
    pytest.importorskip("mujoco")
    import crane_rl.experiments.cross_engine as cross_engine

    monkeypatch.setattr(rep, "CROSS_ENGINE_QUICK_CELLS", (("flat", {}),))
    monkeypatch.setattr(rep, "CROSS_ENGINE_QUICK_STEPS", 4)
    out = tmp_path / "report"
    rep.reproduce(out, quick=True, executor=SerialExecutor(), only=["cross_engine"], progress=False)
    r = json.loads((out / "results.json").read_text())["cross_engine"]
    (run,) = r["runs"]
    assert run["comparison"]["outcome"] == "both walk", run["comparison"]
    assert run["comparison"]["divergence"]["touchdown"] is None  # 4 touchdowns within 1 cm
    for engine in ("crane", "mujoco"):
        assert len(run[engine]["touchdown_x_m"]) == 4 and len(run[engine]["stances"]) == 5
        assert all(p["min_normal_force_n"] > 0 for p in run[engine]["stances"][:4])
    assert r["summary"]["outcomes"]["both walk"] == 1
    assert "| flat ground | HF | 1 | yes | yes |" in (out / "REPORT.md").read_text()

    def must_not_run(spec):
        raise AssertionError("a finished cross-engine check was run again")

    monkeypatch.setattr(cross_engine, "cross_engine_task", must_not_run)
    rep.reproduce(out, quick=True, executor=SerialExecutor(), only=["cross_engine"], progress=False)
