"""A native solver's status as a riimpii claim: one table per backend, one set of rules.

A backend that drives a native solver lists every status its solver can return in a
table ``STATUS_MAP = {native status: (status claim, stop reason)}`` (as cvxpy maps
each solver's codes to its own) and reads it with :func:`native_claim`, which applies
the rules every backend shares:

- a status missing from the table (a solver release newer than the table, or a bug)
  is ``("unknown", "error")``: never a time limit or an interrupt it was not;
- a claim of a solution (``optimal``, ``feasible``) is ``unknown`` when the solver
  left none;
- a ``time_limit`` stop is ``error`` when the backend gave the solver no time limit:
  the solver then stopped early for a reason the backend did not ask for.

The claim is then checked against the problem's own evaluation by ``riimpii.solve``:
``unknown`` with a feasible solution attached becomes ``feasible``. The native status
itself, as a string, goes to ``raw["native_status"]``.
"""

from __future__ import annotations

from collections.abc import Mapping

UNMAPPED = ("unknown", "error")
"""The (status claim, stop reason) of a native status that a backend's table lacks."""

NOT_RUN = "not_run"
"""``raw["native_status"]`` when the native solver reported no status of its own: the
backend decided before calling it (a reduction proved the outcome, the time limit
came first), or abandoned it before it answered."""


def native_claim(
    table: Mapping[str, tuple[str, str]],
    native: str,
    *,
    has_solution: bool,
    time_limited: bool,
) -> tuple[str, str]:
    """(status claim, stop reason) of the native status ``native`` (see the module doc).

    ``has_solution``: the solver left a solution; ``time_limited``: the backend gave
    the solver a wall-clock limit.
    """
    status, stop_reason = table.get(native, UNMAPPED)
    if status in ("optimal", "feasible") and not has_solution:
        status = "unknown"
    if stop_reason == "time_limit" and not time_limited:
        stop_reason = "error"
    return status, stop_reason
