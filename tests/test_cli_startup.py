"""The command line answers at once: ``crane --help``, every ``crane COMMAND --help``, ``--version`` and an
argument refused by the parser need none of torch, TorchRL, tensordict, matplotlib or Pinocchio (seconds
of imports), and the help states what crane is and every option's default."""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import shutil
import subprocess
import sys

import pytest

from crane_rl.cli import build_parser

HEAVY = ("torch", "torchrl", "tensordict", "matplotlib", "pinocchio")

#: Run in a fresh interpreter: the entry point on each ``--help`` and on arguments refused before any work
#: (by the parser, or a training setting checked before torch is imported), then the heavy modules that
#: were imported. One process for all, to keep the suite fast.
_CHILD = """
import contextlib, io, json, sys
from crane_rl.__main__ import main
from crane_rl.cli import build_parser

commands = list(build_parser()._subparsers._group_actions[0].choices)
argvs = [["--help"], ["--version"], *[[c, "--help"] for c in commands],
         ["walk", "--steps", "0"], ["train", "--method", "sgd", "--out", "x"], ["ik-bench", "--targets", "0"],
         ["train", "--set", "gamma=2", "--out", "x"], ["reproduce", "--out", "x", "--executor", "dask"]]
runs = []
for argv in argvs:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exit:
            code = exit.code
    runs.append({"argv": argv, "code": code, "out": out.getvalue(), "err": err.getvalue()})
heavy = sorted(m for m in HEAVY if m in sys.modules)
print(json.dumps({"commands": commands, "runs": runs, "heavy": heavy}))
"""


@pytest.fixture(scope="module")
def child(tmp_path_factory) -> dict:
    code = f"HEAVY = {HEAVY!r}\n{_CHILD}"
    cwd = tmp_path_factory.mktemp("cli")  # a refused command writes nothing, here least of all
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=cwd)
    assert done.returncode == 0, done.stderr[-3000:]
    assert not any(cwd.iterdir()), "a refused command wrote into its folder"
    return json.loads(done.stdout)


def test_help_and_refused_arguments_import_no_heavy_library(child) -> None:
    assert child["heavy"] == [], f"imported by --help or a refused argument: {child['heavy']}"


def test_every_help_exits_0_and_a_refused_argument_exits_2_in_one_line(child) -> None:
    assert len(child["commands"]) >= 8
    for run in child["runs"]:
        argv = " ".join(run["argv"])
        if run["argv"][-1] in ("--help", "--version"):
            assert run["code"] == 0 and run["out"].strip(), (argv, run["err"][-2000:])
        else:
            assert run["code"] == 2, (argv, run["code"])
            err = run["err"].strip().splitlines()
            assert len(err) == 1 and "error" in err[0] and "Traceback" not in run["err"], (argv, err)


def test_top_level_help_says_what_crane_is_and_where_to_start(child) -> None:
    text = " ".join(child["runs"][0]["out"].split())  # argparse wraps the paragraph at the terminal width
    assert "The crane command line." not in text
    assert "CRANE planar biped" in text and "crane walk" in text and "crane reproduce --quick" in text


def test_version_names_the_installed_distribution(child) -> None:
    version = importlib.metadata.version("crane")
    assert child["runs"][1]["out"].strip() == f"crane {version}"
    import crane_dynamics
    import crane_ik
    import crane_rl

    assert crane_rl.__version__ == crane_dynamics.__version__ == crane_ik.__version__ == version


@pytest.mark.skipif(shutil.which("crane") is None, reason="the crane script is not installed")
def test_the_installed_crane_script_answers_help_and_version() -> None:
    done = subprocess.run(["crane", "--version"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.startswith("crane "), done.stderr
    done = subprocess.run(["crane", "walk", "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "--terrain" in done.stdout, done.stderr


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    return dict(parser._subparsers._group_actions[0].choices)


def test_every_option_with_a_default_states_it_in_its_help() -> None:
    missing = []
    for name, parser in _subparsers().items():
        formatter = parser._get_formatter()
        for action in parser._actions:
            if not action.option_strings or action.default is None or action.default is False:
                continue
            if action.default == argparse.SUPPRESS:
                continue
            text = formatter._expand_help(action) if action.help else ""
            if "default" not in text.lower():
                missing.append(f"crane {name} {action.option_strings[-1]}")
    assert not missing, f"options whose --help hides the default: {missing}"


@pytest.mark.parametrize(
    "command, option, default",
    [("train", "--method", "cddpg"), ("train", "--state", "1"), ("walk", "--terrain", "flat")],
)
def test_the_help_of_a_choice_option_names_its_default(command, option, default) -> None:
    parser = _subparsers()[command]
    action = next(a for a in parser._actions if option in a.option_strings)
    text = parser._get_formatter()._expand_help(action)
    assert f"default: {default}" in text or f"default {default}" in text, text


def test_walk_defaults_to_the_papers_hf_controller() -> None:
    args = build_parser().parse_args(["walk"])
    assert args.controller == "hf"
