"""riimpii._numba_cache: compiled numba code is cached outside the package.

Each case runs a fresh interpreter (numba picks a function's cache folder when its
decorator runs, once per process) that imports the module, then defines and calls a
cached function in a scratch module, and reports where the cache files went.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from riimpii import _numba_cache

PACKAGE = Path(_numba_cache.__file__).resolve().parents[1]  # the checkout: riimpii/, models/, solvers/

SCRATCH = '''
import numba

@numba.njit(cache=True)
def twice(x):
    return 2 * x
'''

PROBE = '''
import json, os, pathlib, sys
import riimpii._numba_cache as cache
os.environ["NUMBA_DISABLE_PERFORMANCE_WARNINGS"] = "1"  # numba re-reads its environment on compiling
sys.path.insert(0, sys.argv[1])
import scratch
assert scratch.twice(21) == 42
from numba.core import config
print(json.dumps({"chosen": cache.CACHE_DIR, "config": config.CACHE_DIR,
                  "environ": os.environ.get("NUMBA_CACHE_DIR"),
                  "files": sorted(str(p) for p in pathlib.Path(cache.CACHE_DIR).rglob("*.nbi"))}))
'''


def probe(tmp_path: Path, **environ: str | None) -> dict:
    """Run the probe with these variables (``None`` removes one); its report and the scratch folder."""
    scratch = tmp_path / "scratch"
    scratch.mkdir(exist_ok=True)
    (scratch / "scratch.py").write_text(SCRATCH)
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    env.pop("NUMBA_CACHE_DIR", None)
    for name, value in environ.items():
        if value is None:
            env.pop(name, None)
        else:
            env[name] = value
    done = subprocess.run([sys.executable, "-c", PROBE, str(scratch)], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.splitlines()[-1])
    report["beside_the_source"] = sorted(p.name for p in scratch.rglob("*") if p.suffix in (".nbi", ".nbc"))
    return report


def test_default_is_the_user_cache_folder_not_the_package(tmp_path):
    report = probe(tmp_path)
    folder = str(tmp_path / "xdg" / "riimpii" / "numba")
    assert report["chosen"] == report["config"] == report["environ"] == folder
    assert report["files"] and all(f.startswith(folder) for f in report["files"])
    assert report["beside_the_source"] == []


def test_numba_cache_dir_is_respected(tmp_path):
    mine = tmp_path / "mine"
    report = probe(tmp_path, NUMBA_CACHE_DIR=str(mine))
    assert report["chosen"] == report["config"] == str(mine)
    assert report["files"] and all(f.startswith(str(mine)) for f in report["files"])
    assert not (tmp_path / "xdg").exists()
    assert report["beside_the_source"] == []


@pytest.mark.parametrize("where", ["under_a_file", "empty_variable_and_home_under_a_file"])
def test_an_unwritable_folder_falls_back_to_a_temporary_one(tmp_path, where):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")  # nothing can be created below a file, whoever runs the test
    if where == "under_a_file":
        report = probe(tmp_path, NUMBA_CACHE_DIR=str(blocker / "cache"))
    else:
        report = probe(tmp_path, NUMBA_CACHE_DIR="", XDG_CACHE_HOME=str(blocker / "cache"))
    chosen = Path(report["chosen"])
    assert chosen.name.startswith("riimpii-numba-") and report["config"] == str(chosen)
    assert report["files"], "the function was still cached, in the temporary folder"
    assert not chosen.exists(), "the temporary folder is removed at exit"
    assert report["beside_the_source"] == []


def test_writable_checks_by_creating_a_file(tmp_path):
    assert _numba_cache.writable(str(tmp_path / "new" / "folder"))
    (tmp_path / "file").write_text("")
    assert not _numba_cache.writable(str(tmp_path / "file" / "below"))


def _sources() -> list[Path]:
    return [p for folder in ("riimpii", "models", "solvers") for p in (PACKAGE / folder).rglob("*.py")]


def test_every_module_with_cached_functions_imports_the_cache_module_first():
    cached = re.compile(r"^\s*@.*\bcache\s*=\s*True")  # a decorator asking numba to cache
    late = []
    for path in _sources():
        lines = path.read_text(encoding="utf-8").splitlines()
        first = next((i for i, line in enumerate(lines) if cached.search(line)), None)
        if first is None:
            continue
        if not any(re.match(r"from riimpii import _numba_cache\b", line) for line in lines[:first]):
            late.append(str(path.relative_to(PACKAGE)))
    assert late == []
    assert sum(bool(cached.search(line)) for p in _sources()
               for line in p.read_text(encoding="utf-8").splitlines()) > 10
