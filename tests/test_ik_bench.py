"""crane_ik.benchmark and ``crane ik-bench``: schema, correctness columns and the atomic JSON write.

Timings are reported, never asserted. (Named apart from tests/benchmarks/test_ik_benchmark.py, the
pytest-benchmark module, because both sit in rootless test folders.)
"""

import json

import numpy as np
import pytest

from crane_dynamics.io import write_json
from crane_ik.benchmark import (
    BOLT_LIMITS,
    bolt_robot,
    crane_robot,
    draw_problems,
    format_legend,
    format_table,
    run_benchmark,
)
from crane_rl.cli import main

ROW_KEYS = {
    "method",
    "solver_failures",
    "median_step_us",
    "median_solve_us",
    "max_limit_violation_rad",
    "max_error_m",
    "converged_fraction",
    "outcomes",
}


@pytest.fixture(scope="module")
def report():
    return run_benchmark(seed=1, n_targets=20, methods=("dls", "dls-phi", "qp-daqp", "qp-osqp"), repeats=1)


def test_report_schema_has_both_robots_and_every_row(report):
    assert [r["robot"] for r in report] == ["crane", "bolt"]
    expected = {
        "crane": ["dls", "dls-phi", "qp-daqp", "qp-osqp", "qp-daqp-c", "pink"],  # CRANE's leg compiles
        "bolt": ["dls", "dls-phi", "qp-daqp", "qp-osqp", "pink"],
    }
    for robot in report:
        assert robot["floor_fk_jacobian_us"] > 0.0
        assert [row["method"] for row in robot["rows"]] == expected[robot["robot"]]
        for row in robot["rows"]:
            assert set(row) == ROW_KEYS
            assert 0.0 <= row["converged_fraction"] <= 1.0
    json.dumps(report)  # plain JSON types only


def test_exact_qp_rows_are_correct_on_both_robots(report):
    for robot in report:
        rows = {row["method"]: row for row in robot["rows"]}
        for name in ("qp-daqp", "qp-osqp", "qp-daqp-c"):
            if name not in rows:
                continue
            assert rows[name]["max_limit_violation_rad"] <= 1e-9
            assert rows[name]["max_error_m"] <= 1e-6
            assert rows[name]["converged_fraction"] == 1.0
        # The unconstrained DLS leaves the box on the targets that need the knee beyond its limit.
        assert rows["dls"]["max_limit_violation_rad"] > 0.01
    text = format_table(report)
    assert "crane:" in text and "bolt:" in text and "pink" in text


def test_each_table_states_its_mix_of_targets_and_the_legend_every_column(report):
    text = format_table(report)
    for robot in report:
        reachable = robot["reachable_targets"]
        assert 0 < reachable < robot["n_targets"]
        assert f"{robot['n_targets']} targets ({reachable} reachable, " in text
        assert f"{robot['n_targets'] - reachable} unreachable), seed 1" in text
    legend = " ".join(format_legend().split())
    header = next(line for line in text.splitlines() if line.startswith("method"))
    for column in ("step µs", "solve µs", "max viol rad", "max err m", "converged", "max-iter", "failed"):
        assert column in header and f" {column} " in legend, column
    assert "diverged" in legend and "in [0, 1]" in legend and "[rad]" in legend and "[m]" in legend
    assert "8 in 10" in legend and "0.05-0.4 rad past its upper limit" in legend and "2-20 %" in legend


def test_bolt_leg_is_a_sagittal_two_link_leg_with_our_limits():
    robot = bolt_robot()
    assert robot.leg.thigh_m == pytest.approx(0.2, abs=1e-8) and robot.leg.shank_m == pytest.approx(
        0.2, abs=1e-8
    )
    rng = np.random.default_rng(0)
    for q in rng.uniform(BOLT_LIMITS.lower_rad, BOLT_LIMITS.upper_rad, size=(10, 2)):
        assert np.allclose(robot.kinematics.position(q), robot.leg.forward(q), atol=1e-8)


def test_problem_set_is_seeded_and_mixes_reachable_and_unreachable_targets():
    a, b = draw_problems(crane_robot(), 50, seed=3), draw_problems(crane_robot(), 50, seed=3)
    assert np.array_equal(a.targets_m, b.targets_m) and np.array_equal(a.starts_rad, b.starts_rad)
    assert 0.7 <= a.reachable.mean() <= 0.85
    assert np.any(a.starts_rad[:, 1] == 0.0)  # straight knees included


def test_json_is_written_atomically(tmp_path, report):
    path = tmp_path / "bench.json"
    path.write_text("old")
    write_json(path, report)
    assert json.loads(path.read_text()) == report
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind
    with pytest.raises(NotADirectoryError, match="does not exist"):
        write_json(tmp_path / "missing" / "bench.json", report)


def test_cli_prints_the_table_and_writes_json(tmp_path, capsys, monkeypatch):
    import crane_ik.benchmark as bench

    monkeypatch.setattr(bench, "BENCHMARK_METHODS", ("dls", "qp-daqp"))
    real = bench.run_benchmark
    monkeypatch.setattr(
        bench, "run_benchmark", lambda **kw: real(methods=("dls", "qp-daqp"), repeats=1, **kw)
    )
    out = tmp_path / "ik.json"
    assert main(["ik-bench", "--targets", "5", "--seed", "2", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "qp-daqp" in printed and "FK + Jacobian floor" in printed
    assert "5 targets (5 reachable, 0 unreachable), seed 2" in printed  # the unreachable ones are 9th, 10th
    assert "Columns:" in printed and "diverged" in printed
    data = json.loads(out.read_text())
    assert [r["robot"] for r in data] == ["crane", "bolt"] and data[0]["seed"] == 2
