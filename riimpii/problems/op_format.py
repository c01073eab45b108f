"""Readers for the orienteering-problem (OP) benchmark files.

Two families of published OP instances become a :class:`~riimpii.problems.route.RouteProblem`
with ``objective="prize"``, so every solver and ``evaluate`` work on them unchanged:

- the Tsiligirides (1984) and Chao, Golden & Wasil (1996) text files in the KU Leuven
  (Vansteenwegen) format — an s–t path, Euclidean lengths in unrounded doubles;
- OPLib (Kobeaga, Merino & Lozano 2018) ``.oplib`` files, TSPLIB-style — a cycle
  through the depot, TSPLIB's integer distance functions, an integer cost limit;

plus the EA4OP ``.sol`` solutions published with OPLib. Lengths are in the files' own
units; speed is 1, so a route's "time" is its length and the budget is Tmax or
COST_LIMIT. Every malformed file raises :class:`~riimpii.errors.DataError` with one
line that names the file, the line or keyword, and the reason.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from riimpii.errors import DataError, ProblemError
from riimpii.io import read_text
from riimpii.problems.route import RouteProblem

PathLike = str | os.PathLike[str]

GEO_PI = 3.141592
"""TSPLIB's truncated π of the GEO distance (not ``math.pi``: the integer distances,
and so the published tour lengths, depend on it)."""
GEO_RADIUS = 6378.388
"""TSPLIB's idealised earth radius of the GEO distance, km."""

_OPLIB_SECTIONS = ("NODE_COORD_SECTION", "EDGE_WEIGHT_SECTION", "DISPLAY_DATA_SECTION",
                   "NODE_SCORE_SECTION", "DEPOT_SECTION")
_SOLUTION_SECTIONS = ("NODE_SEQUENCE_SECTION", "DEPOT_SECTION")

# A TSPLIB file: keyword -> (line, value) and section -> (line, [(line, fields), ...]).
_Spec = dict[str, tuple[int, str]]
_Sections = dict[str, tuple[int, list[tuple[int, list[str]]]]]


def read_benchmark(path: PathLike) -> RouteProblem:
    """Read an OP benchmark instance, choosing the reader by the file suffix.

    Parameters
    ----------
    path
        A ``.txt`` Tsiligirides/Chao file (:func:`read_op_instance`) or an ``.oplib``
        file (:func:`read_oplib`).

    Returns
    -------
    RouteProblem
        The instance with ``objective="prize"``.
    """
    path = Path(path)
    readers: dict[str, Callable[[PathLike], RouteProblem]] = {
        ".txt": read_op_instance, ".oplib": read_oplib,
    }
    reader = readers.get(path.suffix.lower())
    if reader is None:
        raise DataError(f"{path}: unknown benchmark suffix {path.suffix!r} "
                        "(expected .txt for Tsiligirides/Chao or .oplib for OPLib)")
    return reader(path)


def read_op_instance(path: PathLike) -> RouteProblem:
    """Read a Tsiligirides/Chao instance in the KU Leuven (Vansteenwegen) text format.

    Line 1 is ``Tmax P`` (the length budget and the number of paths, which must be 1);
    each further line is ``x y score`` (tabs or spaces; CRLF line ends are fine). Point 1
    is the start and point 2 the end, as in the literature, so the problem is an s–t
    path (0-based nodes 0 and 1). Lengths are Euclidean on the unrounded coordinates —
    the published optima are computed that way and some are within 1e-3 of Tmax.

    Parameters
    ----------
    path
        The instance file.

    Returns
    -------
    RouteProblem
        ``nodes`` the points, ``start`` 0, ``end`` 1, ``budget`` Tmax, ``speed`` 1 (time
        = distance), ``node_prize`` the scores, ``name`` the file stem.
    """
    path = Path(path)
    rows = [(n, line.split()) for n, line in enumerate(_lines(path), start=1) if line.strip()]
    if not rows:
        raise DataError(f"{path}: the file is empty (expected 'Tmax P' on line 1)")
    n, head = rows[0]
    where = f"{path}: line {n}"
    if len(head) != 2:
        raise DataError(f"{where}: expected 'Tmax P' (2 values), got {len(head)} values")
    budget = _float(head[0], where)
    if budget <= 0:
        raise DataError(f"{where}: Tmax must be > 0, got {head[0]}")
    if _float(head[1], where) != 1:
        raise DataError(f"{where}: P = {head[1]} paths; only single-path instances (P = 1) "
                        "are supported")
    points = []
    for n, fields in rows[1:]:
        where = f"{path}: line {n}"
        if len(fields) != 3:
            raise DataError(f"{where}: expected 'x y score' (3 values), got {len(fields)} values")
        points.append([_float(token, where) for token in fields])
    if len(points) < 2:
        raise DataError(f"{path}: {len(points)} point(s); the start and end points are needed")
    table = np.array(points)
    return _problem(path, nodes=table[:, :2], start=0, end=1, budget=budget,
                    node_prize=table[:, 2])


def read_oplib(path: PathLike) -> RouteProblem:
    """Read an OPLib instance (TSPLIB-style ``.oplib`` file, ``TYPE : OP``).

    The problem is a cycle through the depot whose total integer length is at most
    COST_LIMIT. Lengths follow TSPLIB exactly (Reinelt 1995, §2): EUC_2D rounds to the
    nearest integer, CEIL_2D rounds up, ATT is the pseudo-Euclidean ⌈√((dx² + dy²)/10)⌉,
    GEO converts DDD.MM degrees-and-minutes with a truncated degree part and takes
    ``int(RRR·acos(…) + 1)`` km on a sphere of RRR = 6378.388 with π = 3.141592;
    EXPLICIT reads the matrix in FULL_MATRIX, UPPER_ROW, LOWER_ROW, UPPER_DIAG_ROW,
    LOWER_DIAG_ROW or their column-wise twins. DISPLAY_DATA is not used for lengths.

    Parameters
    ----------
    path
        The ``.oplib`` file.

    Returns
    -------
    RouteProblem
        ``travel_time`` the (k, k) integer lengths (as floats), ``start = end`` the
        depot, ``budget`` COST_LIMIT, ``speed`` 1, ``node_prize`` the scores — the depot's
        included, as the published ROUTE_SCORE values count it — and ``name`` the file
        stem (NAME is shared by the generations). ``nodes`` are the file's coordinates
        (latitude, longitude in DDD.MM for GEO); an EXPLICIT instance has none, so its
        ``nodes`` are the DISPLAY_DATA coordinates when given, else placeholders
        ``[i, 0]``: for EXPLICIT instances they serve drawing only, never lengths.
    """
    path = Path(path)
    spec, sections = _parse_tsplib(path, _OPLIB_SECTIONS)
    _check_type(path, spec)
    k = _spec_int(path, spec, "DIMENSION")
    budget = _spec_float(path, spec, "COST_LIMIT")
    weight_type = _spec_value(path, spec, "EDGE_WEIGHT_TYPE").upper()
    if weight_type == "EXPLICIT":
        times = _explicit_matrix(path, spec, sections, k)
        if "DISPLAY_DATA_SECTION" in sections:
            nodes = _node_table(path, sections, "DISPLAY_DATA_SECTION", k, width=2)
        else:
            nodes = np.column_stack([np.arange(k, dtype=float), np.zeros(k)])
    elif weight_type in _DISTANCES:
        nodes = _node_table(path, sections, "NODE_COORD_SECTION", k, width=2)
        times = _DISTANCES[weight_type](nodes)
    else:
        line = spec["EDGE_WEIGHT_TYPE"][0]
        raise DataError(f"{path}: line {line}: EDGE_WEIGHT_TYPE {weight_type} is not supported "
                        f"(supported: {', '.join([*_DISTANCES, 'EXPLICIT'])})")
    scores = _node_table(path, sections, "NODE_SCORE_SECTION", k, width=1)[:, 0]
    depot = _single_list(path, sections, "DEPOT_SECTION", k)
    if len(depot) != 1:
        raise DataError(f"{path}: DEPOT_SECTION: expected one depot, got {len(depot)}")
    return _problem(path, nodes=nodes, start=depot[0], end=depot[0], budget=budget,
                    travel_time=times, node_prize=scores)


def read_oplib_solution(path: PathLike) -> dict[str, Any]:
    """Read an EA4OP solution (``.sol``) published with OPLib.

    NODE_SEQUENCE_SECTION lists the 1-based nodes of the cycle, depot first, without the
    return to the depot, terminated by ``-1``; ROUTE_NODES counts those distinct nodes.

    Parameters
    ----------
    path
        The ``.sol`` file.

    Returns
    -------
    dict
        ``route``: 0-based closed tour, depot first and last, as
        :meth:`RouteProblem.evaluate` expects for ``start = end`` (just ``[depot]``
        when the route never leaves it); ``score``: ROUTE_SCORE (depot score included);
        ``cost``: ROUTE_COST, the integer tour length.
    """
    path = Path(path)
    spec, sections = _parse_tsplib(path, _SOLUTION_SECTIONS)
    _check_type(path, spec)
    k = _spec_int(path, spec, "DIMENSION")
    sequence = _single_list(path, sections, "NODE_SEQUENCE_SECTION", k)
    depot = _single_list(path, sections, "DEPOT_SECTION", k)
    if len(depot) != 1:
        raise DataError(f"{path}: DEPOT_SECTION: expected one depot, got {len(depot)}")
    if not sequence or sequence[0] != depot[0]:
        raise DataError(f"{path}: NODE_SEQUENCE_SECTION: the route must start at the depot "
                        f"{depot[0] + 1}")
    if len(sequence) > 1 and sequence[-1] != depot[0]:
        sequence.append(depot[0])
    visited = max(len(sequence) - 1, 1)
    route_nodes = _spec_int(path, spec, "ROUTE_NODES")
    if route_nodes != visited:
        raise DataError(f"{path}: line {spec['ROUTE_NODES'][0]}: ROUTE_NODES is {route_nodes} "
                        f"but NODE_SEQUENCE_SECTION visits {visited} nodes")
    return {
        "route": sequence,
        "score": _spec_float(path, spec, "ROUTE_SCORE", positive=False),
        "cost": _spec_float(path, spec, "ROUTE_COST", positive=False),
    }


# -- TSPLIB distance functions (Reinelt 1995, TSPLIB 95 §2) ---------------------------


def _euclidean(coords: np.ndarray) -> np.ndarray:
    """(k, k) √(dx·dx + dy·dy) as TSPLIB's C code computes it (not ``hypot``)."""
    d = coords[:, None, :] - coords[None, :, :]
    return np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])


def _euc_2d(coords: np.ndarray) -> np.ndarray:
    """EUC_2D: ``(int)(sqrt(dx² + dy²) + 0.5)``, the nearest integer."""
    return np.floor(_euclidean(coords) + 0.5)


def _ceil_2d(coords: np.ndarray) -> np.ndarray:
    """CEIL_2D: the Euclidean length rounded up."""
    return np.ceil(_euclidean(coords))


def _att(coords: np.ndarray) -> np.ndarray:
    """ATT pseudo-Euclidean: r = √((dx² + dy²)/10), then t = trunc(r), t + 1 if t < r."""
    d = coords[:, None, :] - coords[None, :, :]
    r = np.sqrt((d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) / 10.0)
    t = np.trunc(r)
    return np.where(t < r, t + 1.0, t)


def _geo(coords: np.ndarray) -> np.ndarray:
    """GEO: great-circle km between DDD.MM (latitude, longitude) points, TSPLIB style.

    The degree part is truncated (C's ``(int)``), as TSPLIB's FAQ and reference codes
    do; rounding it instead misplaces every point whose minutes are ≥ 30.
    """
    degrees = np.trunc(coords)
    radians = GEO_PI * (degrees + 5.0 * (coords - degrees) / 3.0) / 180.0
    latitude, longitude = radians[:, 0], radians[:, 1]
    q1 = np.cos(longitude[:, None] - longitude[None, :])
    q2 = np.cos(latitude[:, None] - latitude[None, :])
    q3 = np.cos(latitude[:, None] + latitude[None, :])
    # The clip only guards acos against rounding just past ±1 (C would give NaN there).
    cosine = np.clip(0.5 * ((1.0 + q1) * q2 - (1.0 - q1) * q3), -1.0, 1.0)
    lengths = np.trunc(GEO_RADIUS * np.arccos(cosine) + 1.0)
    np.fill_diagonal(lengths, 0.0)  # TSPLIB defines GEO for two different nodes only
    return lengths


_DISTANCES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "EUC_2D": _euc_2d, "CEIL_2D": _ceil_2d, "ATT": _att, "GEO": _geo,
}

# EXPLICIT formats: which triangle (numpy.triu/tril_indices, row-major) and its offset.
# A column-wise triangle read in order is the row-wise mirror triangle, so for a
# symmetric matrix UPPER_COL = LOWER_ROW, LOWER_DIAG_COL = UPPER_DIAG_ROW, and so on.
_TRIANGLES: dict[str, tuple[Callable[..., tuple[np.ndarray, np.ndarray]], int]] = {
    "UPPER_ROW": (np.triu_indices, 1), "LOWER_COL": (np.triu_indices, 1),
    "UPPER_DIAG_ROW": (np.triu_indices, 0), "LOWER_DIAG_COL": (np.triu_indices, 0),
    "LOWER_ROW": (np.tril_indices, -1), "UPPER_COL": (np.tril_indices, -1),
    "LOWER_DIAG_ROW": (np.tril_indices, 0), "UPPER_DIAG_COL": (np.tril_indices, 0),
}


def _explicit_matrix(path: Path, spec: _Spec, sections: _Sections, k: int) -> np.ndarray:
    """The (k, k) EDGE_WEIGHT_SECTION matrix in its EDGE_WEIGHT_FORMAT (mirrored if a triangle)."""
    form = _spec_value(path, spec, "EDGE_WEIGHT_FORMAT").upper()
    if form != "FULL_MATRIX" and form not in _TRIANGLES:
        raise DataError(f"{path}: line {spec['EDGE_WEIGHT_FORMAT'][0]}: EDGE_WEIGHT_FORMAT "
                        f"{form} is not supported (supported: FULL_MATRIX, "
                        f"{', '.join(_TRIANGLES)})")
    _, rows = _section(path, sections, "EDGE_WEIGHT_SECTION")
    values = np.array([_float(token, f"{path}: line {n}") for n, fields in rows
                       for token in fields])
    if form == "FULL_MATRIX":
        expected = k * k
    else:
        indices, offset = _TRIANGLES[form]
        i, j = indices(k, offset)
        expected = len(i)
    if len(values) != expected:
        raise DataError(f"{path}: EDGE_WEIGHT_SECTION: {len(values)} weights, but a {form} "
                        f"matrix of DIMENSION {k} has {expected}")
    if form == "FULL_MATRIX":
        return values.reshape(k, k)
    matrix = np.zeros((k, k))
    matrix[i, j] = values
    matrix[j, i] = values
    return matrix


# -- TSPLIB file structure ----------------------------------------------------------------


def _parse_tsplib(path: Path, known_sections: tuple[str, ...]) -> tuple[_Spec, _Sections]:
    """Split a TSPLIB-style file into ``KEY : value`` entries and numeric data sections.

    A section runs from its keyword to the next line that starts with a keyword (a
    letter), so sections of implicit length (EDGE_WEIGHT_SECTION) need no count here.
    Reading stops at EOF. Unknown keywords are informational (e.g. OPLib's TSPSOL) and
    kept; unknown sections could change the problem (fixed edges), so they are refused.
    """
    spec: _Spec = {}
    sections: _Sections = {}
    rows: list[tuple[int, list[str]]] | None = None
    for n, line in enumerate(_lines(path), start=1):
        fields = line.split()
        if not fields:
            continue
        if not fields[0][0].isalpha():
            if rows is None:
                raise DataError(f"{path}: line {n}: data {fields[0]!r} outside a data section")
            rows.append((n, fields))
            continue
        rows = None
        keyword, colon, value = line.partition(":")
        keyword = keyword.strip().upper()
        if keyword == "EOF":
            break
        if keyword.endswith("_SECTION"):
            if keyword not in known_sections:
                raise DataError(f"{path}: line {n}: unsupported section {keyword} "
                                f"(supported: {', '.join(known_sections)})")
            if keyword in sections:
                raise DataError(f"{path}: line {n}: {keyword} appears twice")
            rows = []
            sections[keyword] = (n, rows)
            continue
        if not colon or len(keyword.split()) != 1:
            raise DataError(f"{path}: line {n}: expected 'KEYWORD : value', got {line.strip()!r}")
        if keyword in spec:
            raise DataError(f"{path}: line {n}: {keyword} appears twice")
        spec[keyword] = (n, value.strip())
    return spec, sections


def _check_type(path: Path, spec: _Spec) -> None:
    kind = _spec_value(path, spec, "TYPE").upper()
    if kind != "OP":
        raise DataError(f"{path}: line {spec['TYPE'][0]}: TYPE is {kind}, expected OP "
                        "(orienteering problem)")


def _spec_value(path: Path, spec: _Spec, keyword: str) -> str:
    if keyword not in spec:
        raise DataError(f"{path}: {keyword}: required keyword is missing")
    line, value = spec[keyword]
    if not value:
        raise DataError(f"{path}: line {line}: {keyword} has no value")
    return value


def _spec_float(path: Path, spec: _Spec, keyword: str, positive: bool = True) -> float:
    value = _float(_spec_value(path, spec, keyword), f"{path}: line {spec[keyword][0]}: {keyword}")
    if value < 0 or (positive and value == 0):
        raise DataError(f"{path}: line {spec[keyword][0]}: {keyword} must be "
                        f"{'> 0' if positive else '>= 0'}, got {value:g}")
    return value


def _spec_int(path: Path, spec: _Spec, keyword: str) -> int:
    value = _int(_spec_value(path, spec, keyword), f"{path}: line {spec[keyword][0]}: {keyword}")
    if value <= 0:
        raise DataError(f"{path}: line {spec[keyword][0]}: {keyword} must be > 0, got {value}")
    return value


def _section(path: Path, sections: _Sections, name: str) -> tuple[int, list[tuple[int, list[str]]]]:
    if name not in sections:
        raise DataError(f"{path}: {name}: required section is missing")
    return sections[name]


def _node_table(path: Path, sections: _Sections, name: str, k: int, width: int) -> np.ndarray:
    """(k, width) values of a section of ``id v1 … v_width`` lines, ordered by node id."""
    _, rows = _section(path, sections, name)
    if len(rows) != k:
        raise DataError(f"{path}: {name}: {len(rows)} lines for DIMENSION {k}")
    table = np.full((k, width), np.nan)
    for n, fields in rows:
        where = f"{path}: line {n}"
        if len(fields) != width + 1:
            raise DataError(f"{where}: {name} expects {width + 1} values per line, "
                            f"got {len(fields)}")
        node = _node(fields[0], where, k)
        if not np.isnan(table[node, 0]):
            raise DataError(f"{where}: {name} lists node {node + 1} twice")
        table[node] = [_float(token, where) for token in fields[1:]]
    return table


def _single_list(path: Path, sections: _Sections, name: str, k: int) -> list[int]:
    """0-based nodes of a section listing node ids terminated by ``-1``."""
    start, rows = _section(path, sections, name)
    nodes: list[int] = []
    for n, fields in rows:
        for token in fields:
            where = f"{path}: line {n}"
            if nodes and nodes[-1] == -1:
                raise DataError(f"{where}: {name}: data after the terminating -1")
            nodes.append(-1 if token == "-1" else _node(token, where, k))
    if not nodes or nodes[-1] != -1:
        raise DataError(f"{path}: line {start}: {name} is not terminated by -1")
    return nodes[:-1]


# -- tokens and construction -------------------------------------------------------------


def _lines(path: Path) -> list[str]:
    return read_text(path).splitlines()


def _float(token: str, where: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise DataError(f"{where}: expected a number, got {token!r}") from None
    if not math.isfinite(value):
        raise DataError(f"{where}: expected a finite number, got {token!r}")
    return value


def _int(token: str, where: str) -> int:
    try:
        return int(token)
    except ValueError:
        raise DataError(f"{where}: expected an integer, got {token!r}") from None


def _node(token: str, where: str, k: int) -> int:
    """0-based node of a 1-based TSPLIB node id."""
    node = _int(token, where)
    if not 1 <= node <= k:
        raise DataError(f"{where}: node {node} out of range 1..{k}")
    return node - 1


def _problem(path: Path, **fields: Any) -> RouteProblem:
    try:
        return RouteProblem(speed=1.0, objective="prize", name=path.stem, **fields)
    except ProblemError as error:
        raise DataError(f"{path}: {error}") from None
