"""The README and the documentation site say what is true.

* README.md stays a user's page: at most 250 lines, and its first code block is the two commands (install
  and reproduce; install and test), exactly.
* Its Python tour runs as written, and so do the Python blocks of the site's pages.
* Its layout table says what ``tests/test_layout.py`` enforces; its command table names every ``crane``
  sub-command.
* No number is typed by hand: the prose of README.md and docs/*.md quotes no number with a unit; the
  results are rendered from the committed reproduction summary (``docs/results/results.json``) and the
  tables are generated (``docs/hooks.py``).
* No tracked file refers to the team's private design notes or to the tracker's issue numbers.
* ``mkdocs build --strict`` passes (when the ``docs`` extra is installed; CI installs it after the tests
  and builds the site itself, so the site is built once there).
"""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"
RESULTS = DOCS / "results" / "results.json"
TWO_COMMANDS = [
    'pip install -e ".[bench]" && crane reproduce --quick --out report',
    'pip install -e ".[test]" && pytest',
]


def _load(name: str, path: Path):
    """The module at ``path`` (loaded once, registered as ``name``: dataclasses need it)."""
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def _fenced_blocks(text: str) -> list[tuple[str, str]]:
    """``(language, code)`` of every fenced block, in order."""
    return [(m.group(1), m.group(2)) for m in re.finditer(r"^```(\w*)\n(.*?)^```\s*$", text, re.S | re.M)]


def _python_blocks(path: Path) -> list[str]:
    return [code for lang, code in _fenced_blocks(path.read_text()) if lang == "python"]


def _pages() -> list[Path]:
    return sorted(DOCS.rglob("*.md"))


# --------------------------------------------------------------------------------------------------
# README


def test_readme_is_short_and_opens_with_the_two_commands() -> None:
    text = README.read_text()
    assert len(text.splitlines()) <= 250
    lang, code = _fenced_blocks(text)[0]
    assert lang == "bash"
    assert code.splitlines() == TWO_COMMANDS


def test_ci_runs_the_readmes_test_command() -> None:
    assert TWO_COMMANDS[1] in (ROOT / ".ci" / "run").read_text().splitlines()


def test_readme_tour_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The README's Python block, as written (it writes a walk's files into the working folder)."""
    (tour,) = _python_blocks(README)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    exec(compile(tour, "README.md", "exec"), {"__name__": "__readme__"})
    assert (tmp_path / "stairs-walk" / "metrics.json").exists()


def test_getting_started_shows_the_readmes_tour() -> None:
    assert _python_blocks(README)[0] in _python_blocks(DOCS / "getting-started.md")


@pytest.mark.parametrize("page", ["configuration.md", "ik.md", "extending.md"])
def test_python_blocks_of_the_site_run(page: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocks = _python_blocks(DOCS / page)
    assert blocks
    monkeypatch.chdir(tmp_path)
    for i, code in enumerate(blocks):
        exec(compile(code, f"{page}[{i}]", "exec"), {"__name__": f"__{page}__"})


def test_layout_table_says_what_test_layout_enforces() -> None:
    allowed = _load("crane_test_layout", ROOT / "tests" / "test_layout.py").ALLOWED
    text = README.read_text()
    section = text[text.index("## Layout") :]
    section = section[: section.index("\n## ", 4)]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("`"):
            for package in re.findall(r"`([\w.]+)`", cells[0]):
                rows[package] = set(re.findall(r"`([\w.]+)`", cells[2]))
    for package, may_import in allowed.items():
        assert package in rows, f"README's layout table has no row for {package}"
        assert rows[package] == may_import, (
            f"{package}: README says {rows[package]}, test_layout {may_import}"
        )


def test_command_table_names_every_subcommand() -> None:
    from crane_rl.cli import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    text = README.read_text()
    section = text[text.index("## Commands") :]
    section = section[: section.index("\n## ", 4)]
    listed = set(re.findall(r"^\| `crane ([\w-]+)", section, re.M))
    assert set(sub.choices) <= listed, f"missing from the README: {sorted(set(sub.choices) - listed)}"
    assert "--version" in listed


# --------------------------------------------------------------------------------------------------
# numbers

UNIT = r"(?:m/s|rad/s|N·m|kg·m²|kg|cm|mm|ms|µs|min|kHz|Hz|rad|deg|°|%|×|m|s|N|J)"
QUOTED = re.compile(rf"(?<![\w.])([-−]?\d+(?:\.\d+)?(?:e-?\d+)?)\s?{UNIT}(?![\w/²])")


def prose(text: str) -> str:
    """``text`` without its code (fenced blocks, inline code), HTML comments and link targets."""
    text = re.sub(r"^```.*?^```\s*$", "", text, flags=re.S | re.M)
    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)
    return re.sub(r"\]\([^)]*\)", "]", text)


def quoted_numbers(text: str) -> list[str]:
    """Every number followed by a unit in the prose of ``text``."""
    return [m.group(1).replace("−", "-") for m in QUOTED.finditer(prose(text))]


def test_the_number_scan_finds_quoted_numbers() -> None:
    """The scan is not vacuous: it sees units in prose and leaves code and figure numbers alone."""
    text = "walks at 0.7 m/s, 18.5° past it, 40 % of steps, 2.5× faster; `--height 0.03` and Fig. 3–4, 5×5"
    assert quoted_numbers(text) == ["0.7", "18.5", "40", "2.5"]


@pytest.mark.parametrize("path", [README, *_pages()], ids=lambda p: str(p.relative_to(ROOT)))
def test_no_page_quotes_a_number_of_its_own(path: Path) -> None:
    """The README and the docs' prose quote no measured number: every result on the site is rendered
    from the committed results file when it is built (a pool match against that file would accept
    about one in five hand-typed values)."""
    quoted = quoted_numbers(path.read_text())
    assert not quoted, (
        f"{path.relative_to(ROOT)} quotes numbers in its prose: {quoted} (render them from {RESULTS.name})"
    )


# --------------------------------------------------------------------------------------------------
# the generated parts


def _hooks():
    return _load("crane_docs_hooks", DOCS / "hooks.py")


def test_results_page_renders_from_the_committed_results() -> None:
    hooks = _hooks()
    results = json.loads(RESULTS.read_text())
    assert {c["id"] for c in results["claims"]} == {f"C{i}" for i in range(1, 7)}
    for kind in hooks.RESULT_BLOCKS:
        assert "|" in hooks.results_block(kind) or kind == "about"
    page = (DOCS / "results.md").read_text()
    assert set(re.findall(r"<!-- crane:results (\w+) -->", page)) == set(hooks.RESULT_BLOCKS)


CONFIGS = [
    ("crane_rl.walking.walker_config", "WalkerConfig"),
    ("crane_dynamics.simulator", "SimConfig"),
    ("crane_dynamics.fast.mujoco_model", "MujocoConfig"),
    ("crane_rl.learning.training", "TrainConfig"),
    ("crane_rl.closed_loop.residual_training", "ResidualTrainConfig"),
]


@pytest.mark.parametrize(("module", "name"), CONFIGS, ids=[c[1] for c in CONFIGS])
def test_configuration_tables_read_the_classes_as_python_does(module: str, name: str) -> None:
    """The hook reads the config classes from their source (not importing torch); it must agree with
    the imported classes: every default, every range, every documented field."""
    hooks = _hooks()
    static = hooks._StaticModule.get(module).config(name)
    imported = hooks._imported_info(getattr(importlib.import_module(module), name))

    def plain(info):
        return {
            "defaults": {
                k: plain(v) if isinstance(v, hooks.ConfigInfo) else v for k, v in info.defaults.items()
            },
            "ranges": info.ranges,
            "doc": info.doc,
        }

    assert plain(static) == plain(imported)
    rows = hooks.config_rows(static)
    undocumented = [r[0] for r in rows if not r[4]]
    assert not undocumented, f"settings without a description in their class's docstring: {undocumented}"
    page = (DOCS / "configuration.md").read_text()
    assert f"crane:config {module}:{name}" in page


def test_model_table_is_the_urdf() -> None:
    from crane_dynamics.model import default_crane

    table = _hooks().model_tables()
    assert f"{default_crane().params.total_mass_kg:.3f} kg" in table


# --------------------------------------------------------------------------------------------------
# private notes and issue numbers


def test_no_tracked_file_names_the_design_notes_or_an_issue_number() -> None:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    notes = re.compile("DESIGN" + r"\.md")
    issue = re.compile(r"\bissues?\s*#\s*\d+|\bissues?\s+\d+\b", re.I)
    wrong = []
    for name in files.splitlines():
        path = ROOT / name
        if not path.is_file() or path.suffix in (".png", ".pt", ".npz", ".so", ".ipynb"):
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for pattern in (notes, issue):
            for match in pattern.finditer(text):
                line = text.count("\n", 0, match.start()) + 1
                wrong.append(f"{name}:{line}: {match.group(0)}")
    assert not wrong, "\n".join(wrong)


# --------------------------------------------------------------------------------------------------
# the site


@pytest.mark.slow
def test_docs_build_strict(tmp_path: Path) -> None:
    for module in ("mkdocs", "material", "mkdocstrings", "mkdocs_jupyter"):
        if importlib.util.find_spec(module) is None:
            pytest.skip(
                f"{module} is not installed (pip install -e '.[docs]'; CI builds the site after the tests)"
            )
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert (tmp_path / "site" / "configuration" / "index.html").exists()
    assert (tmp_path / "site" / "notebooks" / "01_model_and_dynamics" / "index.html").exists()
