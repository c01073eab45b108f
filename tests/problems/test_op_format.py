"""Tests of riimpii.problems.op_format against the published OP benchmark files.

The data live in ``shared/benchmarks/op``, a sibling of the repository root in CI
(read-only); the tests that need them skip with the reason when it is absent.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from riimpii.errors import DataError
from riimpii.problems.op_format import (
    GEO_PI,
    GEO_RADIUS,
    read_benchmark,
    read_op_instance,
    read_oplib,
    read_oplib_solution,
)
from riimpii.problems.route import RouteProblem

ROOT = Path(__file__).resolve().parents[2]
BENCHMARKS = (ROOT / ".." / "shared" / "benchmarks" / "op").resolve()
MISSING = f"OP benchmark data not found at {BENCHMARKS} (shared/ must sit beside the repo)"

# Folder, number of files, points per file and total score (benchmarks README).
CLASSIC_SETS = {
    "tsiligirides/set1": (18, 32, 285),
    "tsiligirides/set2": (11, 21, 450),
    "tsiligirides/set3": (20, 33, 800),
    "chao/set64": (14, 64, 1344),
    "chao/set66": (26, 66, 1680),
}
# EA4OP solved these gen3 instances in 2017, before OPLib commit 8e9cd01 (2020, "Fix Gen3
# scores": scores from rounded depot distances) changed their scores, so ROUTE_SCORE
# counts the old scores. The route and its cost are still valid; here is its prize under
# the current scores (under the pre-fix files it reproduces ROUTE_SCORE exactly).
OUTDATED_GEN3 = {"a280-gen3-50": 7720.0, "rat195-gen3-50": 6141.0, "tsp225-gen3-50": 7584.0}


def _files(pattern: str) -> list:
    """Parameters for each benchmark file, or one skipped parameter when data are absent."""
    if not BENCHMARKS.is_dir():
        return [pytest.param(None, marks=pytest.mark.skip(reason=MISSING), id="no-data")]
    return [pytest.param(path, id=path.stem) for path in sorted(BENCHMARKS.glob(pattern))]


@pytest.fixture(scope="module")
def benchmarks() -> Path:
    if not BENCHMARKS.is_dir():
        pytest.skip(MISSING)
    return BENCHMARKS


@functools.cache
def _oplib(path: Path) -> RouteProblem:
    return read_oplib(path)


def _solution_path(instance: Path) -> Path:
    return BENCHMARKS / "oplib" / "solutions_ea4op" / instance.parent.name / f"{instance.stem}.sol"


# -- Tsiligirides / Chao ---------------------------------------------------------------


@pytest.mark.parametrize("folder", CLASSIC_SETS)
def test_classic_set_loads_with_published_totals(benchmarks: Path, folder: str) -> None:
    n_files, n_points, total = CLASSIC_SETS[folder]
    files = sorted((benchmarks / folder).glob("*.txt"))
    assert len(files) == n_files
    for path in files:
        problem = read_op_instance(path)
        assert problem.n_nodes == n_points
        assert (problem.start, problem.end) == (0, 1)
        assert problem.node_prizes[[0, 1]].tolist() == [0.0, 0.0]
        assert problem.node_prizes.sum() == total
        assert problem.budget == float(re.search(r"_(\d+)$", path.stem).group(1))
        assert problem.speed == 1.0 and problem.objective == "prize"
        assert problem.name == path.stem and problem.travel_time is None


def test_classic_time_is_unrounded_euclidean_distance(benchmarks: Path) -> None:
    problem = read_op_instance(benchmarks / "tsiligirides/set1/tsiligirides_problem_1_budget_05.txt")
    # Lines 2 and 4 of the file: "10.5 14.4 0" (start) and "18 15.9 10".
    assert problem.time_matrix[0, 2] == pytest.approx(math.sqrt(7.5**2 + 1.5**2), rel=1e-15)
    assert problem.time_matrix[2, 0] == problem.time_matrix[0, 2]
    assert problem.node_prizes[2] == 10.0


def test_best_known_budgets_match_the_files(benchmarks: Path) -> None:
    with (benchmarks / "best_known.csv").open(newline="") as stream:
        rows = list(csv.DictReader(stream))
    classic = [row for row in rows if row["set"].startswith(("Tsiligirides", "Chao"))]
    assert len(classic) == sum(n for n, _, _ in CLASSIC_SETS.values())
    for row in classic:
        (path,) = benchmarks.glob(f"*/*/{row['instance']}.txt")
        problem = read_op_instance(path)
        assert float(row["budget"]) == problem.budget, row["instance"]
        assert int(row["n_points"]) == problem.n_nodes, row["instance"]
    for row in (row for row in rows if row["set"].startswith("OPLib")):
        gen = row["set"].removeprefix("OPLib-")
        problem = _oplib(benchmarks / "oplib" / "instances" / gen / f"{row['instance']}.oplib")
        assert float(row["budget"]) == problem.budget, row["instance"]
        assert int(row["n_points"]) == problem.n_nodes, row["instance"]


# -- OPLib -----------------------------------------------------------------------------


def test_oplib_instance_and_solution_counts(benchmarks: Path) -> None:
    assert len(list(benchmarks.glob("oplib/instances/gen*/*.oplib"))) == 180
    assert len(list(benchmarks.glob("oplib/solutions_ea4op/gen*/*.sol"))) == 180


@pytest.mark.parametrize("instance", _files("oplib/instances/gen*/*.oplib"))
def test_ea4op_solution_reproduces_published_score_and_cost(instance: Path) -> None:
    problem = _oplib(instance)
    solution = read_oplib_solution(_solution_path(instance))
    route = solution["route"]
    assert route[0] == route[-1] == problem.start == problem.end
    result = problem.evaluate({"route": route})
    assert result["feasible"], result["violations"]
    assert result["time"] == solution["cost"] <= problem.budget
    assert result["prize"] == OUTDATED_GEN3.get(instance.stem, solution["score"])


@pytest.mark.parametrize("instance", _files("oplib/instances/gen*/*.oplib"))
def test_oplib_scores_follow_the_generation_rule(instance: Path) -> None:
    """OPLib's score rules; gen3 uses the depot row of the distances, so checks them too."""
    problem = _oplib(instance)
    i = np.arange(1, problem.n_nodes + 1)
    depot = problem.time_matrix[problem.start]
    expected = {
        "gen1": np.ones(problem.n_nodes),
        "gen2": 1 + (7141 * (i - 1) + 73) % 100,
        "gen3": 1 + np.floor(99 * depot / depot.max()),
        "gen4": 1 + (7141 * (i - 1) + 73) % 100,
    }[instance.parent.name]
    if instance.parent.name == "gen3":
        expected[problem.start] = 0  # the gen3 depot scores 0 (benchmarks README)
    np.testing.assert_array_equal(problem.node_prizes, expected)
    assert problem.start == 0 and problem.name == instance.stem
    assert np.all(problem.time_matrix == np.round(problem.time_matrix))
    np.testing.assert_array_equal(problem.time_matrix, problem.time_matrix.T)


def test_read_benchmark_dispatches_on_suffix(benchmarks: Path) -> None:
    txt = benchmarks / "chao/set64/chao_set_64_1_15.txt"
    oplib = benchmarks / "oplib/instances/gen1/att48-gen1-50.oplib"
    assert read_benchmark(txt).to_dict() == read_op_instance(txt).to_dict()
    assert read_benchmark(oplib).to_dict() == read_oplib(oplib).to_dict()


# -- distance functions and formats on small hand-made files --------------------------


def _write_oplib(tmp_path: Path, body: str, name: str = "tiny.oplib", **keys: str) -> Path:
    spec = {"NAME": "tiny", "TYPE": "OP", "DIMENSION": "3", "COST_LIMIT": "100", **keys}
    header = "".join(f"{key} : {value}\n" for key, value in spec.items())
    path = tmp_path / name
    path.write_text(header + body + "NODE_SCORE_SECTION\n1 0\n2 5\n3 7\n"
                    "DEPOT_SECTION\n1\n-1\nEOF\n")
    return path


@pytest.mark.parametrize(("weight_type", "expected"), [
    ("EUC_2D", [[0, 5, 1], [5, 0, 4], [1, 4, 0]]),  # |(3,4)| = 5, 1.414 -> 1, 3.606 -> 4
    ("CEIL_2D", [[0, 5, 2], [5, 0, 4], [2, 4, 0]]),  # 1.414 -> 2, |(2,3)| = 3.606 -> 4
    ("ATT", [[0, 2, 1], [2, 0, 2], [1, 2, 0]]),  # ceil(sqrt(25/10)) = 2, ceil(sqrt(0.2)) = 1
])
def test_coordinate_distances(tmp_path: Path, weight_type: str, expected: list) -> None:
    path = _write_oplib(tmp_path, "NODE_COORD_SECTION\n1 0 0\n2 3 4\n3 1 1\n",
                        EDGE_WEIGHT_TYPE=weight_type)
    problem = read_oplib(path)
    np.testing.assert_array_equal(problem.time_matrix, expected)
    assert problem.node_prizes.tolist() == [0, 5, 7] and problem.budget == 100


def test_geo_distance_truncates_degrees(tmp_path: Path) -> None:
    # 1.50 is 1° 50' = 1.8333°, not 2° − 0.5 (rounding the degree part); 0.30 is 0.5°.
    path = _write_oplib(tmp_path, "NODE_COORD_SECTION\n1 0.00 0.00\n2 1.50 0.00\n3 0.00 0.30\n",
                        EDGE_WEIGHT_TYPE="GEO")
    km_per_degree = GEO_RADIUS * GEO_PI / 180.0
    times = read_oplib(path).time_matrix
    assert times[0, 1] == int(km_per_degree * (1 + 50 / 60) + 1.0) == 205
    assert times[0, 2] == int(km_per_degree * 0.5 + 1.0) == 56
    assert times[0, 0] == 0


@pytest.mark.parametrize(("form", "weights"), [
    ("FULL_MATRIX", "0 2 3\n2 0 4\n3 4 0"),
    ("UPPER_ROW", "2 3\n4"),
    ("LOWER_ROW", "2\n3 4"),
    ("UPPER_DIAG_ROW", "0 2 3 0 4 0"),
    ("LOWER_DIAG_ROW", "0 2 0 3 4 0"),
    ("UPPER_COL", "2 3 4"),
    ("LOWER_COL", "2 3 4"),
])
def test_explicit_formats(tmp_path: Path, form: str, weights: str) -> None:
    path = _write_oplib(tmp_path, f"EDGE_WEIGHT_SECTION\n{weights}\n",
                        EDGE_WEIGHT_TYPE="EXPLICIT", EDGE_WEIGHT_FORMAT=form)
    problem = read_oplib(path)
    np.testing.assert_array_equal(problem.time_matrix, [[0, 2, 3], [2, 0, 4], [3, 4, 0]])
    np.testing.assert_array_equal(problem.nodes[:, 0], [0, 1, 2])  # placeholders


def test_explicit_uses_display_data_for_coordinates(tmp_path: Path) -> None:
    path = _write_oplib(tmp_path, "EDGE_WEIGHT_SECTION\n2 3\n4\n"
                        "DISPLAY_DATA_SECTION\n1 10 20\n2 30 40\n3 50 60\n",
                        EDGE_WEIGHT_TYPE="EXPLICIT", EDGE_WEIGHT_FORMAT="UPPER_ROW",
                        DISPLAY_DATA_TYPE="TWOD_DISPLAY")
    problem = read_oplib(path)
    np.testing.assert_array_equal(problem.nodes[:, :2], [[10, 20], [30, 40], [50, 60]])
    assert problem.time_matrix[0, 1] == 2


def test_solution_route_is_closed(tmp_path: Path) -> None:
    path = tmp_path / "tiny.sol"
    path.write_text("NAME: tiny\nTYPE: OP\nDIMENSION: 3\nCOST_LIMIT: 100\nROUTE_NODES: 3\n"
                    "ROUTE_SCORE: 12\nROUTE_COST: 9\nNODE_SEQUENCE_SECTION\n1\n3\n2\n-1\n"
                    "DEPOT_SECTION\n1\n-1\nEOF\n")
    assert read_oplib_solution(path) == {"route": [0, 2, 1, 0], "score": 12.0, "cost": 9.0}


# -- malformed files -------------------------------------------------------------------


GOOD_OPLIB = ("NAME : tiny\nTYPE : OP\nDIMENSION : 3\nCOST_LIMIT : 100\n"
              "EDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n1 0 0\n2 3 4\n3 1 1\n"
              "NODE_SCORE_SECTION\n1 0\n2 5\n3 7\nDEPOT_SECTION\n1\n-1\nEOF\n")


def _oplib_text(old: str, new: str) -> str:
    """A valid tiny .oplib file with its first ``old`` replaced by ``new``."""
    assert old in GOOD_OPLIB
    return GOOD_OPLIB.replace(old, new, 1)


@pytest.mark.parametrize(("name", "text", "message"), [
    ("classic.txt", "5\t1\r\n1\t2\t0\r\n3\tx\t0\r\n", r"classic\.txt: line 3: expected a number, got 'x'"),
    ("classic.txt", "5 2\n1 2 0\n3 4 0\n", r"line 1: P = 2 paths"),
    ("classic.txt", "5 1\n1 2 0\n3 4\n", r"line 3: expected 'x y score' \(3 values\), got 2"),
    ("classic.txt", "", r"classic\.txt: the file is empty"),
    ("classic.txt", "5 1\n1 2 0\n", r"1 point\(s\)"),
    ("classic.txt", "5 1\n1 2 0\n3 4 -1\n", r"node_prize\[1\]: must be >= 0"),
    ("bad.oplib", _oplib_text("TYPE : OP", "TYPE : TSP"), r"line 2: TYPE is TSP, expected OP"),
    ("bad.oplib", _oplib_text("3 1 1\n", ""), r"NODE_COORD_SECTION: 2 lines for DIMENSION 3"),
    ("bad.oplib", _oplib_text("2 3 4", "2 3 4.x"), r"line 8: expected a number, got '4.x'"),
    ("bad.oplib", _oplib_text("EUC_2D", "MAN_2D"), r"line 5: EDGE_WEIGHT_TYPE MAN_2D is not supported"),
    ("bad.oplib", _oplib_text("COST_LIMIT : 100\n", ""), r"COST_LIMIT: required keyword is missing"),
    ("bad.oplib", _oplib_text("DEPOT_SECTION\n1\n-1\n", ""), r"DEPOT_SECTION: required section is missing"),
    ("bad.oplib", _oplib_text("\n-1\n", "\n"), r"line 14: DEPOT_SECTION is not terminated by -1"),
    ("bad.oplib", _oplib_text("2 5", "4 5"), r"line 12: node 4 out of range 1\.\.3"),
    ("bad.oplib", _oplib_text("2 5", "3 5"), r"line 13: NODE_SCORE_SECTION lists node 3 twice"),
    ("bad.oplib", _oplib_text("DIMENSION : 3", "DIMENSION : three"),
     r"line 3: DIMENSION: expected an integer, got 'three'"),
    ("bad.oplib", _oplib_text("EOF\n", "FIXED_EDGES_SECTION\n1 2\n-1\n"),
     r"line 17: unsupported section FIXED_EDGES_SECTION"),
    ("bad.oplib", GOOD_OPLIB[: GOOD_OPLIB.index("2 3 4") + 3],  # truncated mid-line
     r"NODE_COORD_SECTION: 2 lines for DIMENSION 3"),
    ("bad.oplib", "NAME : tiny\n1 2 3\n", r"line 2: data '1' outside a data section"),
    ("bad.txt.gz", "", r"bad\.txt\.gz: unknown benchmark suffix '\.gz'"),
])
def test_malformed_files_raise_one_line_data_error(
    tmp_path: Path, name: str, text: str, message: str
) -> None:
    path = tmp_path / name
    path.write_bytes(text.encode())
    with pytest.raises(DataError, match=message) as caught:
        read_benchmark(path)
    assert type(caught.value) is DataError
    assert str(caught.value).startswith(str(path)) and "\n" not in str(caught.value)


def test_explicit_weight_count_and_format_are_checked(tmp_path: Path) -> None:
    path = _write_oplib(tmp_path, "EDGE_WEIGHT_SECTION\n2 3\n", EDGE_WEIGHT_TYPE="EXPLICIT",
                        EDGE_WEIGHT_FORMAT="UPPER_ROW")
    with pytest.raises(DataError, match="EDGE_WEIGHT_SECTION: 2 weights, but a UPPER_ROW matrix "
                                        "of DIMENSION 3 has 3"):
        read_oplib(path)
    path = _write_oplib(tmp_path, "EDGE_WEIGHT_SECTION\n2 3 4\n", EDGE_WEIGHT_TYPE="EXPLICIT",
                        EDGE_WEIGHT_FORMAT="FUNCTION")
    with pytest.raises(DataError, match="line 6: EDGE_WEIGHT_FORMAT FUNCTION is not supported"):
        read_oplib(path)


def test_missing_file_and_bad_solution(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"nothing\.oplib: no such file"):
        read_benchmark(tmp_path / "nothing.oplib")
    path = tmp_path / "bad.sol"
    path.write_text("TYPE: OP\nDIMENSION: 3\nROUTE_NODES: 3\nROUTE_SCORE: 12\nROUTE_COST: 9\n"
                    "NODE_SEQUENCE_SECTION\n1\n3\n-1\nDEPOT_SECTION\n1\n-1\nEOF\n")
    with pytest.raises(DataError, match="line 3: ROUTE_NODES is 3 but NODE_SEQUENCE_SECTION "
                                        "visits 2 nodes"):
        read_oplib_solution(path)
    path.write_text(path.read_text().replace("1\n3\n-1", "2\n3\n-1"))
    with pytest.raises(DataError, match="the route must start at the depot 1"):
        read_oplib_solution(path)


# -- benchmark files are problem files ----------------------------------------------------


def test_load_problem_reads_benchmark_files_by_suffix_and_by_content(tmp_path: Path) -> None:
    from riimpii.bench.suites import data_folder
    from riimpii.problems.files import load_problem, load_solution, problem_format

    oplib = data_folder() / "oplib" / "kroA150-gen3-50.oplib"
    chao = data_folder() / "chao" / "set64" / "chao_set_64_1_15.txt"
    assert load_problem(oplib).to_dict() == read_oplib(oplib).to_dict()
    assert load_problem(chao).to_dict() == read_op_instance(chao).to_dict()
    for source, expected in ((oplib, "oplib"), (chao, "op-text")):
        renamed = tmp_path / f"{source.stem}.dat"
        renamed.write_bytes(source.read_bytes())
        assert problem_format(renamed.read_text()) == expected
        assert load_problem(renamed).time_matrix.tolist() == load_problem(source).time_matrix.tolist()
    json_problem = tmp_path / "route.txt"
    json_problem.write_text(json.dumps(RouteProblem(nodes=[[0, 0], [3, 4]], start=0, end=1,
                                                    budget=6.0).to_dict()))
    assert load_problem(json_problem).budget == 6.0
    route = load_solution(oplib.with_suffix(".sol"))["route"]
    assert route == read_oplib_solution(oplib.with_suffix(".sol"))["route"]
    assert load_problem(oplib).evaluate({"route": route})["prize"] == 5019


def test_a_broken_benchmark_file_names_its_line_through_load_problem(tmp_path: Path) -> None:
    from riimpii.problems.files import load_problem

    path = tmp_path / "broken.dat"
    path.write_text("NAME : x\nTYPE : TSP\nDIMENSION : 2\n")
    with pytest.raises(DataError, match=r"broken\.dat: line 2: TYPE is TSP, expected OP"):
        load_problem(path)
    path.write_text("10 1\n0 0 0\n1 x 0\n")
    with pytest.raises(DataError, match=r"broken\.dat: line 3: expected a number, got 'x'"):
        load_problem(path)
