"""What a process pays on its first ``solve`` it pays once: the second imports nothing.

The first solve of a kind imports the backends (``riimpii.registry``) and, on the first
compiled evaluation, numba's compiler; each runs in a fresh interpreter here, since this
test process has imported them long before.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

PROBE = """
import json, sys
from riimpii import solve
from riimpii.problems.scenarios import default_route_problem, default_trajectory_problem
new = {}
for kind, problem, backend in (("route", default_route_problem(), "greedy"),
                               ("trajectory", default_trajectory_problem(), "straight")):
    for call in (1, 2):
        seen = set(sys.modules)
        solve(problem, backend, seed=call)
        new[f"{kind} {call}"] = sorted(set(sys.modules) - seen)
print(json.dumps(new))
"""


def test_the_second_solve_of_each_kind_imports_nothing():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=900,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert done.returncode == 0, done.stderr
    new = json.loads(done.stdout.splitlines()[-1])
    assert any(name.startswith("riimpii.solvers.") for name in new["route 1"])  # the registry's load
    assert "riimpii.problems.flight_kernel" in new["trajectory 1"]  # the first compiled evaluation
    assert new["route 2"] == [] and new["trajectory 2"] == []
