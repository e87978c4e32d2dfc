"""mkdocs hooks: the pages' generated parts, so that no number on the site is typed by hand.

A page asks for a generated block with an HTML comment on a line of its own:

* ``<!-- crane:config MODULE:CLASS PREFIX -->`` — a table of every setting of the configuration
  dataclass ``CLASS`` (its groups' settings included, by dotted path): default, unit, valid range (the
  class's ``RANGES`` table) and the description from its docstring's ``Attributes:`` section. ``PREFIX``
  (optional) is prepended to each path, e.g. ``sim.`` for the simulator's settings of ``crane walk --set``
  and ``mujoco.`` for the MuJoCo engine's.
* ``<!-- crane:model -->`` — the robot's parameters and joint limits, read from ``urdf/crane.urdf``.
* ``<!-- crane:results KIND -->`` — tables of the committed reproduction results
  (``docs/results/results.json``, written by ``crane reproduce --quick``): ``verdicts``, ``about``,
  ``flat``, ``ik``, ``training``, ``stairs``, ``stones``, ``random_stones``, ``cross_engine`` (the
  report's own section, :func:`crane_rl.report.sections.report_cross_engine`).

The notebooks (``notebooks/*.py``, jupytext percent files) are added to the site from the repository's
``notebooks/`` folder; mkdocs-jupyter renders them without executing them.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import json
import math
import re
import warnings
from pathlib import Path
from typing import Any

try:
    from mkdocs.plugins import event_priority
except ImportError:  # the tables render without mkdocs too (the tests check them)

    def event_priority(priority):
        return lambda f: f


ROOT = Path(__file__).resolve().parent.parent
RESULTS_FILE = ROOT / "docs" / "results" / "results.json"
DIRECTIVE = re.compile(r"^<!--\s*crane:(\w+)\s*(.*?)\s*-->\s*$", re.MULTILINE)

# --------------------------------------------------------------------------------------------------
# notebooks


@event_priority(100)  # before mkdocs-jupyter's on_files, which turns them into notebook pages
def on_files(files, config):
    from mkdocs.structure.files import File

    for path in sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.py")):
        files.append(
            File(
                f"notebooks/{path.name}",
                src_dir=str(ROOT),
                dest_dir=config["site_dir"],
                use_directory_urls=config["use_directory_urls"],
            )
        )
    return files


def on_page_markdown(markdown: str, page, config, files) -> str:
    def expand(match: re.Match) -> str:
        kind, arg = match.group(1), match.group(2)
        if kind == "config":
            return config_table(arg)
        if kind == "model":
            return model_tables()
        if kind == "results":
            return results_block(arg)
        if kind == "events":
            return events_table()
        raise ValueError(f"{page.file.src_path}: unknown directive crane:{kind}")

    return DIRECTIVE.sub(expand, markdown)


AUTOREF = re.compile(r"<autoref ([^>]*)>(.*?)</autoref>", re.DOTALL)


def on_page_content(html: str, page, config, files) -> str:
    """Docstrings write units in brackets (``[0, max_phase] [-]``), which markdown reads as a reference
    link: such a reference (no dotted target, not one mkdocstrings made) goes back to its text."""

    def unwrap(match: re.Match) -> str:
        attrs, title = match.groups()
        found = re.search(r'\bidentifier="([^"]*)"', attrs)
        identifier = found.group(1) if found else ""
        if not found or "." in identifier or re.search(r"\boptional\b", attrs):
            return match.group(0)
        return f"[{title}][{identifier}]"

    return AUTOREF.sub(unwrap, html)


# --------------------------------------------------------------------------------------------------
# configuration tables


def _rst_to_md(text: str) -> str:
    """Docstring markup to markdown: ``x`` -> `x`, :class:`~a.b.C` -> `C`, :func:`a.b` -> `a.b`;
    brackets escaped (``[0, 1] [-]`` is not a link), pipes escaped (table cells)."""

    def role(m: re.Match) -> str:
        target = m.group(2)
        return "`" + (target.split(".")[-1] if m.group(1) else target) + "`"

    text = re.sub(r":\w+:`(~?)([^`]+)`", role, text)
    text = re.sub(r"``([^`]+)``", r"`\1`", text)
    parts = re.split(r"(`[^`]*`)", text)  # leave code spans alone
    parts = [p if p.startswith("`") else p.replace("[", "\\[").replace("]", "\\]") for p in parts]
    return "".join(parts).replace("|", "\\|")


def attribute_docs(doc: str) -> dict[str, str]:
    """``{field name: description}`` from the ``Attributes:`` section of a class docstring (an entry
    ``a, b: text`` documents both)."""
    lines = doc.splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == "Attributes:")
    except StopIteration:
        return {}
    out: dict[str, str] = {}
    indent = None
    current: list[str] = []
    names: list[str] = []

    def flush() -> None:
        for name in names:
            out[name] = " ".join(current).strip()

    for line in lines[start + 1 :]:
        if not line.strip():
            continue
        lead = len(line) - len(line.lstrip())
        if indent is None:
            indent = lead
        if lead < indent:
            break
        entry = re.match(r"^([\w, ]+):\s*(.*)$", line.strip()) if lead == indent else None
        if entry:
            flush()
            names = [n.strip() for n in entry.group(1).split(",")]
            current = [entry.group(2)]
        else:
            current.append(line.strip())
    flush()
    return out


def _unit(description: str, why: str) -> str:
    """The unit: the first ``[...]`` of the description, else the range's reason if it starts with one."""
    for match in re.finditer(r"\[([^\]\[]{1,20})\]", description):
        text = match.group(1).strip()
        if not re.search(r"\d\s*,|^\s*[-+]?\d", text):  # not an interval or a shape like [0, 1]
            return text
    head = re.split(r"[;,]", why, maxsplit=1)[0].strip()
    if re.fullmatch(r"(m|m/s|s|rad|rad/s|rad/m|rad s/m|N|N·m|kg|Hz)", head):
        return head
    return ""


def _value(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return f"`{value}`"
    if isinstance(value, float):
        return f"`{value:g}`"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, tuple | list):
        if value and all(isinstance(v, tuple | list) for v in value):
            return f"{len(value)} entries"
        return "`(" + ", ".join(_value(v).strip("`") for v in value) + ")`"
    return f"`{value}`"


def _range_text(rng, unit: str = "") -> str:
    if rng is None:
        return ""
    text = f"`{rng.interval()}`"
    if rng.off is not None:
        text += f" or `{rng.off:g}` (off)"
    if rng.max_items:
        text += f", at most {rng.max_items} values"
    why = rng.why
    head, _, rest = (re.split(r"([;,])", why, maxsplit=1) + ["", ""])[:3]
    if unit and head.strip() == unit:  # the unit column says it already
        why = rest.strip()
    if why:
        text += f" — {_rst_to_md(why)}"
    return text


@dataclasses.dataclass
class ConfigInfo:
    """What a configuration table needs of a config dataclass: its docstring, its fields' defaults (a
    nested config's as a :class:`ConfigInfo`) and its ``RANGES``."""

    doc: str
    defaults: dict[str, Any]
    ranges: dict[str, Any]


def config_info(module: str, name: str) -> ConfigInfo:
    """The class ``module:name`` read statically (its module is not imported: the trainers' configs live
    beside torch); by importing it if the static reading fails."""
    try:
        return _StaticModule.get(module).config(name)
    except _NotStatic:
        with warnings.catch_warnings():  # e.g. TorchRL's deprecation notices on import
            warnings.simplefilter("ignore")
            return _imported_info(getattr(importlib.import_module(module), name))


def _imported_info(cls: type) -> ConfigInfo:
    default = cls()
    defaults = {}
    for f in dataclasses.fields(cls):
        value = getattr(default, f.name)
        nested = dataclasses.is_dataclass(value) and not isinstance(value, type)
        defaults[f.name] = _imported_info(type(value)) if nested else value
    return ConfigInfo(inspect.getdoc(cls) or "", defaults, dict(getattr(cls, "RANGES", {})))


class _NotStatic(Exception):
    """A name or default the static reader does not evaluate."""


class _StaticModule:
    """A module's top-level names, evaluated from its source on demand: literals, arithmetic, calls of
    standard-library, numpy and light crane functions, and the module's own constants and dataclasses."""

    _cache: dict[str, _StaticModule] = {}
    #: Imported for real when a name comes from them (cheap and side-effect free).
    LIGHT = ("math", "numpy", "typing", "collections", "crane_dynamics.config_paths", "crane_dynamics.limits")

    @classmethod
    def get(cls, module: str) -> _StaticModule:
        if module not in cls._cache:
            cls._cache[module] = cls(module)
        return cls._cache[module]

    def __init__(self, module: str) -> None:
        import importlib.util

        spec = importlib.util.find_spec(module)
        if spec is None or not spec.origin or not spec.origin.endswith(".py"):
            raise _NotStatic(module)
        self.name = module
        self.tree = ast.parse(Path(spec.origin).read_text())
        self.values: dict[str, Any] = {}
        self.defs: dict[str, ast.AST] = {}
        self.imports: dict[str, tuple[str, str | None]] = {}
        for node in self.tree.body:
            if isinstance(node, ast.ClassDef):
                self.defs[node.name] = node
            elif (
                isinstance(node, ast.Assign)
                and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name)
            ):
                self.defs[node.targets[0].id] = node.value
            elif (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and node.value is not None
            ):
                self.defs[node.target.id] = node.value
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for alias in node.names:
                    self.imports[alias.asname or alias.name] = (node.module, alias.name)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    self.imports[alias.asname or alias.name.split(".")[0]] = (alias.name, None)

    def lookup(self, name: str) -> Any:
        if name in self.values:
            return self.values[name]
        if name in self.defs:
            node = self.defs[name]
            value = ("class", self, node) if isinstance(node, ast.ClassDef) else self.evaluate(node)
        elif name in self.imports:
            module, attr = self.imports[name]
            if module == "dataclasses" and attr == "field":
                value = _field
            elif module.startswith(self.LIGHT) or attr is None and module in self.LIGHT:
                real = importlib.import_module(module)
                value = real if attr is None else getattr(real, attr)
            elif module.startswith("crane_"):
                value = _StaticModule.get(module).lookup(attr)
            else:
                raise _NotStatic(f"{self.name}: {name} from {module}")
        elif hasattr(__builtins__, name) if not isinstance(__builtins__, dict) else name in __builtins__:
            value = __builtins__[name] if isinstance(__builtins__, dict) else getattr(__builtins__, name)
        else:
            raise _NotStatic(f"{self.name}: {name}")
        self.values[name] = value
        return value

    def evaluate(self, node: ast.AST) -> Any:
        bound = {n.id for n in ast.walk(node) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)} | {
            a.arg for n in ast.walk(node) if isinstance(n, ast.Lambda) for a in n.args.args
        }
        names = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)} - bound
        scope = {}
        for n in names:
            value = self.lookup(n)
            # A class used as a value: only as a default factory.
            scope[n] = (
                _ClassRef(*value[1:]) if isinstance(value, tuple) and value[:1] == ("class",) else value
            )
        try:
            return eval(compile(ast.Expression(node), self.name, "eval"), {"__builtins__": {}, **scope})
        except Exception as err:  # noqa: BLE001 - anything the static reading cannot do
            raise _NotStatic(f"{self.name}: {ast.unparse(node)}: {err}") from None

    def config(self, name: str) -> ConfigInfo:
        if name not in self.defs:  # imported from another module
            found = self.lookup(name)
            if isinstance(found, tuple) and found[:1] == ("class",) and found[1] is not self:
                return found[1].config(found[2].name)
        node = self.defs.get(name)
        if not isinstance(node, ast.ClassDef) or node.bases:
            raise _NotStatic(f"{self.name}: {name}")
        defaults, ranges = {}, {}
        for item in node.body:
            if not isinstance(item, ast.AnnAssign) or not isinstance(item.target, ast.Name):
                continue
            field_name = item.target.id
            if "ClassVar" in ast.unparse(item.annotation):
                if field_name == "RANGES" and item.value is not None:
                    ranges = self.evaluate(item.value)
                continue
            if item.value is None:
                raise _NotStatic(f"{name}.{field_name} has no default")
            value = self.evaluate(item.value)
            if isinstance(value, _Factory):
                factory = value.factory
                value = factory.info() if isinstance(factory, _ClassRef) else factory()
            defaults[field_name] = value
        return ConfigInfo(ast.get_docstring(node) or "", defaults, ranges)


@dataclasses.dataclass
class _ClassRef:
    module: _StaticModule
    node: ast.ClassDef

    def info(self) -> ConfigInfo:
        return self.module.config(self.node.name)


@dataclasses.dataclass
class _Factory:
    factory: Any


def _field(*, default_factory: Any = None, **_: Any) -> Any:
    if default_factory is None:
        raise _NotStatic("field() without default_factory")
    return _Factory(default_factory)


def config_rows(info: ConfigInfo, prefix: str = "") -> list[list[str]]:
    """One row per leaf setting of a configuration: path, default, unit, range, description (a field
    whose default is a configuration is a group: its leaves follow, by dotted path)."""
    docs = attribute_docs(info.doc)
    rows = []
    for name, value in info.defaults.items():
        if isinstance(value, ConfigInfo):
            rows += config_rows(value, f"{prefix}{name}.")
            continue
        description = docs.get(name, "")
        rng = info.ranges.get(name)
        unit = _unit(description, rng.why if rng else "")
        rows.append(
            [f"`{prefix}{name}`", _value(value), unit, _range_text(rng, unit), _rst_to_md(description)]
        )
    return rows


def md_table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def config_table(arg: str) -> str:
    target, _, prefix = arg.partition(" ")
    module, _, name = target.partition(":")
    return md_table(
        ["setting", "default", "unit", "valid range", "what it does"],
        config_rows(config_info(module, name), prefix),
    )


# --------------------------------------------------------------------------------------------------
# the model


def model_tables() -> str:
    import numpy as np

    from crane_dynamics.model import default_crane

    p = default_crane().params
    links = [
        [name, f"{link.mass_kg:.3f}", f"{link.length_m:.3f}", f"{link.com_m:.4g}", f"{link.inertia_kgm2:.6f}"]
        for name, link in (("torso", p.torso), ("thigh", p.thigh), ("shank", p.shank))
    ]
    out = md_table(
        ["link", "mass [kg]", "length [m]", "COM from proximal joint [m]", "inertia [kg·m²]"], links
    )
    out += f"\nTotal mass {p.total_mass_kg:.3f} kg; straight leg {p.leg_length_m:.3f} m (hip to foot).\n\n"
    joints = ["q1 left hip", "q2 left knee", "q3 right hip", "q4 right knee"]
    rows = [
        [
            joint,
            f"{np.rad2deg(p.lower_limits_rad[i]):.0f}",
            f"{np.rad2deg(p.upper_limits_rad[i]):.0f}",
            f"{p.effort_limits_nm[i]:g}",
            f"{p.velocity_limits_radps[i]:g}",
        ]
        for i, joint in enumerate(joints)
    ]
    out += md_table(["joint", "lower [deg]", "upper [deg]", "effort [N·m]", "velocity [rad/s]"], rows)
    return out


# --------------------------------------------------------------------------------------------------
# results


def load_results() -> dict:
    return json.loads(RESULTS_FILE.read_text())


def _num(value: Any, digits: int = 3) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "—"
        return f"{value:.{digits}g}"
    return str(value)


def results_block(kind: str) -> str:
    results = load_results()
    render = RESULT_BLOCKS.get(kind)
    if render is None:
        raise ValueError(f"crane:results {kind}: unknown; known: {', '.join(RESULT_BLOCKS)}")
    return render(results)


def _pm(pair: Any, digits: int = 3, scale: float = 1.0) -> str:
    """``mean ± sd`` of a ``[mean, sd]`` pair (a plain number as it is)."""
    if isinstance(pair, list | tuple) and len(pair) == 2:
        if pair[0] is None:
            return "—"
        return f"{_num(pair[0] * scale, digits)} ± {_num(pair[1] * scale, digits)}"
    return _num(pair * scale if isinstance(pair, float) else pair, digits)


def _steps(pair: list) -> str:
    return "—" if pair[0] is None else f"{pair[0]:.0f} ± {pair[1]:.0f}"


def about(results: dict) -> str:
    a = results["about"]
    walk = next((results[n] for n in ("stairs", "stones", "random_stones") if n in results), None)
    training = results.get("training")
    lines = [
        f"Produced by `{a['command']}` (crane {a['crane_version']}, results version {a['results_version']}; "
        f"{'quick mode: small budgets' if a['quick'] else 'full budgets'}) and summarised by "
        "`python docs/results/summarize.py REPORT_DIR`.",
    ]
    if walk is not None:
        lines.append(
            f"Walking: seeds {', '.join(str(s) for s in walk['seeds'])}, {walk['steps']} steps per walk, "
            f"start pose perturbed with std {_num(walk['init_noise_rad'])} rad, contact model "
            f"`{walk['contact_model']}`, physics checks `{walk['physics_checks']}`; HFCDDPG-CL is the "
            f"shipped residual (training seed {walk.get('residual_policy_seed')})."
        )
    if training is not None:
        lines.append(
            f"Training: seeds {', '.join(str(s) for s in training['seeds'])}, "
            f"{training['env_steps_per_run']} environment steps per run."
        )
    return "\n\n".join(lines) + "\n"


def verdicts(results: dict) -> str:
    rows = [
        [
            c["id"],
            _rst_to_md(c["claim"]),
            c.get("source", ""),
            f"**{c['verdict']}**",
            _rst_to_md(c["summary"]),
        ]
        for c in results["claims"]
    ]
    table = md_table(["claim", "the paper says", "paper", "verdict", "measured"], rows)
    criteria = "\n".join(f"- **{c['id']}**: {_rst_to_md(c['criterion'])}" for c in results["claims"])
    return table + "\nThe criterion of each verdict, fixed in `crane_rl.report.claims`:\n\n" + criteria + "\n"


def flat(results: dict) -> str:
    r = results.get("walk_flat")
    if r is None:
        return "*(not in the results file)*\n"
    rows = [
        ["walked all steps", _num(r["success"])],
        ["steps", r["steps"]],
        ["distance [m]", _num(r["distance_m"])],
        ["mean speed [m/s]", _num(r["mean_speed_mps"])],
        [
            "step length, last 10 steps [m]",
            _pm([r["step_length_m"]["last10_mean"], r["step_length_m"]["last10_std"]]),
        ],
        ["period, last 10 steps [s]", _pm([r["period_s"]["last10_mean"], r["period_s"]["last10_std"]])],
        ["step-to-step change of the post-impact state, last step", _num(r["convergence"]["last"])],
    ]
    return md_table(["timed baseline gait, PD, flat ground", "value"], rows)


def ik(results: dict) -> str:
    out = ""
    s = results.get("ik_singularity")
    if s is not None:
        rows = [
            [
                "direct inverse",
                _num(s["direct_max_speed_radps"][0]),
                _num(s["direct_max_speed_radps"][1]),
                _num(s["direct_final_error_m"]),
            ],
            [
                f"DLS (λ = {_num(s['damping'])})",
                _num(s["dls_max_speed_radps"][0]),
                _num(s["dls_max_speed_radps"][1]),
                _num(s["dls_final_error_m"]),
            ],
        ]
        out += "**Near the singularity** (the swing knee driven to straight; Fig. 3–4):\n\n" + md_table(
            ["method", "max hip rate [rad/s]", "max knee rate [rad/s]", "final foot error [m]"], rows
        )
    c = results.get("ik_constraints")
    if c is not None:
        peak = c.get("peak_knee_deg")  # results written before it was recorded have none
        rows = [
            [f"`{m}`"]
            + ([_num(peak[m], 4)] if peak else [])
            + [_num(c["final_knee_deg"][m], 4), _num(c["max_violation_rad"][m])]
            for m in c["final_knee_deg"]
        ]
        header = ["method"] + (["peak knee [deg]"] if peak else [])
        out += (
            f"\n**At the joint limit** (a target that needs the knee at {_num(c['required_knee_deg'])}°, "
            f"limit {_num(c['limit_deg'])}°; Fig. 5–6):\n\n"
            + md_table(header + ["final knee [deg]", "largest limit violation [rad]"], rows)
        )
    return out or "*(not in the results file)*\n"


def training(results: dict) -> str:
    t = results.get("training")
    if t is None:
        return "*(not in the results file)*\n"
    rows = []
    for state, a in sorted(t["aggregate"].items()):
        rows.append(
            [
                state,
                _num(a["paper_ratio"]),
                _pm(a["ratio"]),
                _pm(a["plateau_ratio"]),
                f"{_steps(a['cddpg_steps_to_converge'])} ({a['cddpg_censored']} never)",
                f"{_steps(a['ddpg_steps_to_converge'])} ({a['ddpg_censored']} never)",
                _pm(a["cddpg_final_normalized_reward"]),
                _pm(a["ddpg_final_normalized_reward"]),
                sum(a["cddpg_violations"]),
                sum(a["ddpg_violations"]),
            ]
        )
    header = [
        "state",
        "paper: DDPG / CDDPG",
        "ours: steps ratio",
        "ratio to own plateau",
        "CDDPG steps to converge",
        "DDPG steps to converge",
        "CDDPG final reward",
        "DDPG final reward",
        "CDDPG violations",
        "DDPG violations",
    ]
    return (
        md_table(header, rows)
        + f"\nConvergence: {_rst_to_md(t['convergence_definition'])}. A run that never converges counts with "
        "its last step (censored), so the ratio is a lower bound. Rewards are normalised by the optimal "
        "return.\n"
    )


def walking(results: dict, name: str) -> str:
    from crane_rl.report.paper import PAPER_SAME

    r = results.get(name)
    if r is None:
        return "*(not in the results file)*\n"
    paper = PAPER_SAME.get(r["terrain"], {})
    unit = {"height_m": "[m]", "step_length_m": "[m]"}.get(r["parameter"], "")
    rows = []
    for cell, controllers in r["summary"].items():
        for controller, s in controllers.items():
            paper_same = paper.get(controller, {}).get(float(cell))
            ends = ", ".join(f"{k} {v}" for k, v in sorted(s.get("terminations", {}).items())) or "—"
            rows.append(
                [
                    cell,
                    controller,
                    f"{s['walked_runs']} / {s['n_runs']}",
                    f"{s['physical_runs']} / {s['n_runs']}",
                    _pm(s["same_deg"]),
                    _num(paper_same, 4),
                    _num(s.get("same_foothold_deg")),
                    _num(s.get("mae_foothold_deg")),
                    _num(
                        None
                        if s.get("foothold_mean_abs_error_m") is None
                        else 100 * s["foothold_mean_abs_error_m"]
                    ),
                    _num(None if s.get("misplaced_fraction") is None else 100 * s["misplaced_fraction"]),
                    ends,
                ]
            )
    header = [
        f"{r['parameter'].replace('_m', '').replace('_', ' ')} {unit}",
        "controller",
        "walked",
        "physical",
        "SAME [deg]",
        "paper SAME",
        "SAME, foothold steps [deg]",
        "mean abs error, foothold steps [deg]",
        "foothold error [cm]",
        "misplaced [%]",
        "ended by",
    ]
    return md_table(header, rows)


def cross_engine(results: dict) -> str:
    """The cross-engine check as ``REPORT.md`` has it (the same renderer, on the summary's runs)."""
    from crane_rl.report.sections import report_cross_engine

    r = results.get("cross_engine")
    if r is None:
        return "*(not in the results file)*\n"
    return report_cross_engine(r)


RESULT_BLOCKS = {
    "about": about,
    "verdicts": verdicts,
    "flat": flat,
    "ik": ik,
    "training": training,
    "stairs": lambda r: walking(r, "stairs"),
    "stones": lambda r: walking(r, "stones"),
    "random_stones": lambda r: walking(r, "random_stones"),
    "cross_engine": cross_engine,
}


# --------------------------------------------------------------------------------------------------
# events


def events_table() -> str:
    from crane_dynamics import events

    rows = [[f"`{kind.value}`", _rst_to_md(events.REASON_TEXT[kind])] for kind in events.EventKind]
    return md_table(["kind", "what happened"], rows)
