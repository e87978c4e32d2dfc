"""The folder layout is the architecture: each package imports only the layers below it (README, Layout).

Every ``import`` in a package's files is read with ``ast`` (lazy imports inside functions included).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: package -> the project packages its modules may import (besides itself)
ALLOWED = {
    "crane_dynamics": set(),
    "crane_ik": {"crane_dynamics"},
    "crane_rl.learning": {"crane_dynamics"},
    "crane_rl.report": {"crane_dynamics"},
    "crane_rl.walking": {"crane_dynamics", "crane_ik", "crane_rl.learning", "crane_rl.report"},
    "crane_rl.closed_loop": {
        "crane_dynamics", "crane_ik", "crane_rl.learning", "crane_rl.report", "crane_rl.walking",
    },
    "crane_rl.experiments": {
        "crane_dynamics", "crane_ik", "crane_rl.learning", "crane_rl.report", "crane_rl.walking",
        "crane_rl.closed_loop", "crane_rl.cli",
    },
}  # fmt: skip


def _layer(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] in ("crane_dynamics", "crane_ik"):
        return parts[0]
    if parts[0] == "crane_rl":
        return ".".join(parts[:2]) if len(parts) > 1 else "crane_rl"
    return None


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
    return found


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_a_package_imports_only_the_layers_below_it(package: str) -> None:
    folder = ROOT.joinpath(*package.split("."))
    files = sorted(folder.rglob("*.py"))
    assert files, folder
    wrong = []
    for path in files:
        for module in _imports(path):
            layer = _layer(module)
            if layer is not None and layer != package and layer not in ALLOWED[package]:
                wrong.append(f"{path.relative_to(ROOT)} imports {module}")
    assert not wrong, "\n".join(wrong)


def test_every_crane_rl_module_lives_in_a_layer() -> None:
    """crane_rl's top level holds only the command line; every other module sits in a subpackage."""
    top = sorted(p.name for p in (ROOT / "crane_rl").glob("*.py"))
    assert top == ["__init__.py", "__main__.py", "cli.py"]
    for sub in ("learning", "walking", "closed_loop", "report", "experiments", "commands"):
        init = ROOT / "crane_rl" / sub / "__init__.py"
        assert ast.get_docstring(ast.parse(init.read_text())), f"{init} needs its one-line docstring"


def test_no_source_file_is_git_ignored() -> None:
    """A .gitignore pattern once swallowed a new package (``report/``): CI's clone then lacked it."""
    import shutil
    import subprocess

    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    files = [
        str(p.relative_to(ROOT))
        for pkg in ("crane_dynamics", "crane_ik", "crane_rl")
        for p in (ROOT / pkg).rglob("*.py")
    ]
    ignored = subprocess.run(
        ["git", "check-ignore", "--no-index", *files], cwd=ROOT, capture_output=True, text=True
    ).stdout.split()
    assert not ignored, f"ignored by .gitignore: {ignored}"
