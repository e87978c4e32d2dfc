"""The compile cache is verified before a library is loaded (its bytes against the hash its metadata
records, then its symbols, ABI and structures): a damaged or foreign library is rebuilt once and the fast
backend runs; the compiler runs under a time limit."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from crane_dynamics.fast import build
from crane_dynamics.fast.build import FastBackendError, load_library
from crane_dynamics.fast.codegen import generate_source

#: A child process: the fast backend on a short walk of the foothold walker (whose fast path is the C
#: library); prints whether it ran compiled, its warnings.
_RUN_FAST = textwrap.dedent(
    """
    import json, warnings
    from crane_dynamics.gait import standing_start
    from crane_dynamics.model import default_crane
    from crane_dynamics.simulator import HybridSimulator, SimConfig
    from crane_dynamics.terrain import flat
    from crane_rl.walking.walker import FootholdGait
    from crane_rl.walking.walker_config import default_walker_config

    terrain = flat()
    sim = HybridSimulator(default_crane(), terrain, SimConfig(max_time_s=0.3, backend="fast"))
    config = default_walker_config({"control.controller": "hf"})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rollout = sim.start(FootholdGait(terrain, config), standing_start(sim))
        compiled = rollout._compiled is not None
        rollout.advance()
        result = rollout.finish()
    print(json.dumps({"compiled": compiled, "samples": len(result.t),
                      "warnings": [str(w.message) for w in caught]}))
    """
)


def _child(code: str, cache: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "CRANE_CACHE_DIR": str(cache)}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def built_cache(tmp_path_factory) -> Path:
    """A cache folder holding the fast backend's library and its metadata, built in a child process (this
    process never maps the file the tests then damage)."""
    cache = tmp_path_factory.mktemp("crane-cache")
    proc = _child(_RUN_FAST, cache)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["compiled"]
    assert len(list(cache.glob("crane_fast_*.so"))) == 1 and len(list(cache.glob("crane_fast_*.json"))) == 1
    return cache


def _foreign_library(tmp_path: Path, body: str) -> bytes:
    source, out = tmp_path / "foreign.c", tmp_path / "foreign.so"
    source.write_text(body)
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(out), str(source)], check=True, timeout=120)
    return out.read_bytes()


def _record_hash(meta: Path, data: bytes) -> None:
    record = json.loads(meta.read_text())
    record["sha256"] = hashlib.sha256(data).hexdigest()
    meta.write_text(json.dumps(record))


def _damage(kind: str, so: Path, meta: Path, tmp_path: Path) -> None:
    if kind == "truncated":  # head -c 20000 of the library copied over it
        so.write_bytes(so.read_bytes()[:20000])
    elif kind == "foreign":
        so.write_bytes(_foreign_library(tmp_path, "int foreign(void) { return 1; }\n"))
    elif kind == "garbage":
        so.write_bytes(b"\x7fELF not really a library" * 100)
    elif kind == "no-metadata":
        meta.unlink()
    elif kind == "foreign-with-its-hash":  # both rewritten: it loads, and lacks every crane symbol
        data = _foreign_library(tmp_path, "int foreign(void) { return 1; }\n")
        so.write_bytes(data)
        _record_hash(meta, data)
    elif kind == "other-abi-with-its-hash":
        data = _foreign_library(tmp_path, "int crane_abi_version(void) { return 1; }\n")
        so.write_bytes(data)
        _record_hash(meta, data)
    else:
        raise AssertionError(kind)


@pytest.mark.parametrize(
    "kind",
    ["truncated", "foreign", "garbage", "no-metadata", "foreign-with-its-hash", "other-abi-with-its-hash"],
)
def test_a_damaged_cached_library_is_rebuilt_and_the_fast_backend_runs(built_cache, tmp_path, kind):
    cache = tmp_path / "cache"
    shutil.copytree(built_cache, cache)
    (so,) = cache.glob("crane_fast_*.so")
    meta = so.with_suffix(".json")
    _damage(kind, so, meta, tmp_path)
    proc = _child(_RUN_FAST, cache)  # a child: a library that kills its process must not kill pytest
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-3000:])
    report = json.loads(proc.stdout)
    assert report["compiled"], report
    rebuilt = [w for w in report["warnings"] if "rebuilding it" in w]
    assert len(rebuilt) == 1 and len(report["warnings"]) == 1, report["warnings"]
    assert "\n" not in rebuilt[0]
    assert json.loads(meta.read_text())["sha256"] == hashlib.sha256(so.read_bytes()).hexdigest()
    # And the next process loads the rebuilt library as it is, silently.
    again = json.loads(_child(_RUN_FAST, cache).stdout)
    assert again["compiled"] and not again["warnings"] and again["samples"] == report["samples"]


def test_a_rebuild_that_fails_too_is_a_backend_error(built_cache, tmp_path, monkeypatch, crane_model):
    """A compiler whose output does not load: the cached copy is damaged, the rebuild gives garbage too, so
    the fast backend is unavailable (FastBackendError, which the simulator turns into its one warning)."""
    cache = tmp_path / "cache"
    shutil.copytree(built_cache, cache)
    (so,) = cache.glob("crane_fast_*.so")
    so.write_bytes(b"garbage")
    fake = tmp_path / "fakecc"
    fake.write_text('#!/bin/sh\nwhile [ "$1" != "-o" ]; do shift; done\necho garbage > "$2"\n')
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    monkeypatch.setenv("CRANE_CACHE_DIR", str(cache))
    monkeypatch.setattr(build, "_loaded", {})
    with pytest.raises(FastBackendError, match="does not load"):
        load_library(generate_source(crane_model.pinned))


@pytest.fixture(scope="module")
def crane_model():
    from crane_dynamics.model import default_crane

    return default_crane()


def test_a_compiler_that_never_returns_is_stopped(tmp_path, monkeypatch, crane_model):
    fake = tmp_path / "slowcc"
    fake.write_text("#!/bin/sh\nsleep 20\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    monkeypatch.setenv("CRANE_CC_TIMEOUT_S", "0.5")
    monkeypatch.setenv("CRANE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(build, "_loaded", {})
    start = time.monotonic()
    with pytest.raises(FastBackendError, match=r"slowcc' did not finish within 0.5 s \(CRANE_CC_TIMEOUT_S\)"):
        load_library(generate_source(crane_model.pinned))
    assert time.monotonic() - start < 10.0
    assert not list((tmp_path / "cache").glob("crane_fast_*"))  # nothing left to load


def test_the_compile_timeout_must_be_a_positive_number(tmp_path, monkeypatch, crane_model):
    monkeypatch.setenv("CRANE_CC_TIMEOUT_S", "soon")
    monkeypatch.setenv("CRANE_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(build, "_loaded", {})
    with pytest.raises(FastBackendError, match="CRANE_CC_TIMEOUT_S must be a positive number"):
        load_library(generate_source(crane_model.pinned))
