"""The error and warning classes of riimpii.

Misuse raises; outcomes are statuses. Every error shares :class:`RiimpiiError` and
also inherits the builtin it matches, so ``except ValueError`` keeps working. Messages
are one line that names the field and the reason: ``"budget: must be > 0, got -5"``.
"""

from __future__ import annotations


class RiimpiiError(Exception):
    """Base class of every error riimpii raises on purpose."""


class ProblemError(RiimpiiError, ValueError):
    """A problem, scenario or model definition is invalid (names the field)."""


class SolutionError(RiimpiiError, ValueError):
    """A solution cannot be evaluated at all (wrong shape, index out of range)."""


class DataError(RiimpiiError, ValueError):
    """A data file (NetCDF field, chart image, mask, benchmark text) is unusable."""


class OptionError(RiimpiiError, ValueError):
    """An unknown backend option or an option value out of its range."""


class BackendError(RiimpiiError, LookupError):
    """A backend name is unknown, already registered, or cannot solve the problem."""


class BackendNotInstalledError(RiimpiiError, ImportError):
    """A backend's optional solver package is not installed (names the extra)."""


class SolverError(RiimpiiError, RuntimeError):
    """A native solver failed or answered something its backend cannot read.

    A fault of the backend or of the solver, not of the user's input: the backend
    turns it into the stop reason ``error`` (with the message in ``raw["error"]``)
    rather than letting it reach the caller.
    """


class PerformanceWarning(UserWarning):
    """Work takes a slow path that nobody chose (the message says how to avoid it).

    The results are right, so it warns instead of raising: e.g. a current field whose
    class gives no compiled form for the flight kernel.
    """
