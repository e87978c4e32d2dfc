"""Write ``docs/results/results.json``, the numbers the documentation's results page renders, from a
reproduction's folder.

    crane reproduce --quick --out report
    python docs/results/summarize.py report

The file keeps the verdicts and every experiment's aggregate results of ``report/results.json`` and
leaves out what is per run or per machine: the runs of each walking cell, figure paths, run folders and
the IK benchmark (timings of the machine that ran it); of the cross-engine check it keeps every run's
outcome and comparison, not its per-stance figures. Nothing in it is typed by hand.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
WALKING = ("stairs", "stones", "random_stones")
WALK_KEYS = ("terrain", "parameter", "seeds", "steps", "init_noise_rad", "physics_checks", "contact_model")


def summarize(report: Path) -> dict:
    full = json.loads((report / "results.json").read_text())
    payloads = {p.stem: json.loads(p.read_text()) for p in sorted((report / "results").glob("*.json"))}
    quick = {p["quick"] for p in payloads.values()}
    versions = {p["version"] for p in payloads.values()}
    if len(quick) != 1 or len(versions) != 1:
        raise SystemExit(f"{report}: results of mixed modes or versions ({quick}, {versions})")
    import crane_rl

    out: dict = {
        "about": {
            "command": "crane reproduce --quick" if quick == {True} else "crane reproduce",
            "quick": quick.pop(),
            "results_version": versions.pop(),
            "crane_version": getattr(crane_rl, "__version__", None),
            "experiments": sorted(payloads),
        },
        "claims": full["claims"],
    }
    if "walk_flat" in full:
        flat = dict(full["walk_flat"])
        for key in ("folder", "replays"):
            flat.pop(key, None)
        flat["convergence"] = {"last": (flat.get("convergence") or {}).get("per_step", [None])[-1]}
        out["walk_flat"] = flat
    for name in ("ik_singularity", "ik_constraints"):
        if name in full:
            out[name] = {k: v for k, v in full[name].items() if k != "figure"}
    if "training" in full:
        t = full["training"]
        out["training"] = {
            k: t[k] for k in ("seeds", "env_steps_per_run", "convergence_definition", "aggregate")
        }
    if "cross_engine" in full:
        out["cross_engine"] = cross_engine(full["cross_engine"])
    for name in WALKING:
        if name in full:
            r = full[name]
            out[name] = {**{k: r.get(k) for k in WALK_KEYS}, "summary": r["summary"]}
            policy = r.get("residual_policy") or {}
            out[name]["residual_policy_seed"] = policy.get("seed")
    return out


def cross_engine(r: dict) -> dict:
    """The cross-engine check without the per-stance figures of each run (its report section renders
    from what is kept: the summary, the cells, every run's outcome and comparison, and the touchdowns of
    the runs the engines do not both walk)."""
    if r.get("skipped"):
        return {"skipped": r["skipped"]}
    runs = []
    for run in r["runs"]:
        apart = run["comparison"]["outcome"] != "both walk"
        kept = {k: v for k, v in run.items() if k not in ("crane", "mujoco")}
        for engine in ("crane", "mujoco"):
            drop = ("stances",) if apart else ("stances", "touchdown_x_m")
            kept[engine] = {k: v for k, v in run[engine].items() if k not in drop}
        runs.append(kept)
    return {**{k: v for k, v in r.items() if k != "runs"}, "runs": runs}


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    summary = summarize(Path(argv[0]))
    target = HERE / "results.json"
    target.write_text(json.dumps(summary, indent=1, sort_keys=False) + "\n")
    print(f"wrote {target} ({target.stat().st_size // 1024} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
