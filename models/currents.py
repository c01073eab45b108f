"""Ocean current fields: horizontal water velocity (u east, v north) in m/s.

A :class:`CurrentField` maps horizontal positions ``xy`` (metres, x east, y north) and
times ``t`` (seconds, the mission clock) to the water velocity there. Currents are
horizontal; they act at every depth unless the field :attr:`~CurrentField.varies_with_depth`
(a grid with a depth axis), whose ``velocity`` then also takes depths. Every field is
an immutable, picklable frozen dataclass; ``velocity`` is fully vectorised because it is
the hot path of every path evaluation (population x samples, ~10^5 points a call).

The JSON form of each field (``to_dict`` / :func:`current_from_dict`) is the
``current`` entry of the trajectory problem in ``FORMATS.md``; ``None`` is still water.

One class is the whole description of a current type: defining a subclass with a
``type_name`` (``class Drift(CurrentField, type_name="drift")``) registers it for
:func:`current_from_dict`, and its :meth:`CurrentField.kernel_terms` tells the compiled
flight kernel (``riimpii.problems.flight_kernel``) how to evaluate it, as the plain
arrays of :class:`KernelTerms`. This module defines that description and does not
import the problem layer, which reads it.
"""

from __future__ import annotations

import math
import re
import warnings
import weakref
from abc import ABC, abstractmethod
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from riimpii.errors import DataError, PerformanceWarning, ProblemError
from riimpii.io import check_input_file
from riimpii.validation import (
    check_keys,
    finite_array,
    finite_number,
    instances,
    integer,
    mapping,
    positive,
)

__all__ = [
    "CurrentField",
    "GridCurrent",
    "GridTerm",
    "KernelTerms",
    "LambVortex",
    "LambVortexField",
    "LinearCurrent",
    "LinearTerm",
    "ScheduleTerm",
    "ScheduledCurrent",
    "StillWater",
    "SumCurrent",
    "VortexTerm",
    "current_from_dict",
    "speed_bounds",
]


class CurrentField(ABC):
    """A horizontal ocean current field c(x, y, t) in m/s.

    Subclasses are frozen dataclasses whose init fields fully describe them; derived
    arrays are rebuilt on unpickling (``__reduce__`` re-runs the constructor), so they
    stay read-only and validated.

    A subclass defined with a class keyword ``type_name`` is registered under it: its
    JSON form ``{"type": type_name, ...}`` is built by its :meth:`from_dict` through
    :func:`current_from_dict`, so a problem file can name it. The name is the class's
    ``type_name`` attribute. A name already taken by another class is an error;
    redefining the same class (same module and qualified name, as a re-run notebook
    cell does) replaces it.
    """

    type_name: ClassVar[str]  # the JSON "type" that current_from_dict dispatches on

    def __init_subclass__(cls, type_name: str | None = None, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "velocity" in cls.__dict__ and "kernel_terms" not in cls.__dict__:
            # The inherited terms describe the parent's velocity, not this one.
            cls.kernel_terms = CurrentField.kernel_terms  # type: ignore[method-assign]
        if type_name is not None:
            _register(cls, type_name)

    @abstractmethod
    def velocity(self, xy: np.ndarray, t: float | np.ndarray = 0.0) -> np.ndarray:
        """Water velocity at positions ``xy`` and times ``t``.

        Parameters
        ----------
        xy : array_like, shape (..., 2)
            Horizontal positions (x east, y north), metres.
        t : float or array_like, shape broadcastable to ``xy.shape[:-1]``
            Times, seconds on the mission clock (a single time or one per point).

        Returns
        -------
        ndarray, shape (..., 2)
            (u east, v north), m/s.
        """

    @property
    @abstractmethod
    def is_steady(self) -> bool:
        """True when the field does not depend on time."""

    @property
    def varies_with_depth(self) -> bool:
        """True when the field depends on depth; its ``velocity`` then takes ``depth=``.

        False by default: the field acts the same at every depth, and ``velocity`` is
        called with positions and times only.
        """
        return False

    def velocity_at(self, xy: np.ndarray, t: float | np.ndarray = 0.0,
                    depth: float | np.ndarray | None = None) -> np.ndarray:
        """Water velocity at positions ``xy``, times ``t`` and depths ``depth`` (m, ≥ 0 down).

        ``velocity(xy, t, depth=depth)`` for a field that :attr:`varies_with_depth`,
        else ``velocity(xy, t)`` (the same numbers at every depth). ``depth`` broadcasts
        like ``t``; ``None`` is the surface (depth 0).
        """
        if depth is None or not self.varies_with_depth:
            return self.velocity(xy, t)
        return self.velocity(xy, t, depth=depth)

    def kernel_terms(self) -> KernelTerms | None:
        """This field as the terms the compiled flight kernel evaluates, or ``None``.

        :class:`KernelTerms` are plain arrays of the few forms the kernel compiles
        (linear fields, Lamb vortices, grids, schedules of terms), summed in order; they must
        give the same velocity as :meth:`velocity` (to rounding). ``None`` means no
        compiled form: paths in this field are flown by the numpy reference evaluator,
        the same numbers several times slower per path (about ten times for the
        vortex case of ``benchmarks/cost_kernel.py``).

        A subclass that does not define this method (or redefines :meth:`velocity`
        without it) has no compiled form, and its first use warns once per class with
        :class:`~riimpii.errors.PerformanceWarning`: a slowdown that nobody chose
        should be seen, while a class that defines this method and returns
        ``None`` has made that choice (and should say why in its own docstring). The
        warning is not an error because the numbers are right.
        """
        if type(self) not in _WARNED:
            _WARNED.add(type(self))
            warnings.warn(
                f"current {type(self).__qualname__}: no compiled form (it does not define "
                "kernel_terms), so paths are flown by the numpy reference, several times slower; "
                "define kernel_terms() returning KernelTerms, or None to say it has none",
                PerformanceWarning, stacklevel=2)
        return None

    def to_dict(self) -> dict | None:
        """The ``FORMATS.md`` form; :func:`current_from_dict` rebuilds the same field.

        By default ``{"type": type_name}`` plus each init field under its name (tuples
        and arrays as lists), the form the default :meth:`from_dict` reads. A field
        whose values are not plain numbers, strings or lists of them overrides both.
        """
        kind = getattr(type(self), "type_name", None)
        if kind is None:
            raise ProblemError(f"current: {type(self).__qualname__} has no JSON form; give it "
                               "one with a type_name (class ...(CurrentField, type_name=...))")
        return {"type": kind, **{f.name: _plain(getattr(self, f.name)) for f in fields(self) if f.init}}

    @classmethod
    def from_dict(cls, value: Mapping, base_dir: str | Path | None = None,
                  field: str = "current") -> CurrentField:
        """Build the field from its JSON form (see :func:`current_from_dict`).

        By default the keys are ``"type"`` and the init fields of the dataclass (those
        without a default are required), passed to the constructor, which validates
        them; an error names the field path, e.g. ``current.speed``.
        """
        init = [f for f in fields(cls) if f.init]
        required = [f.name for f in init if f.default is MISSING and f.default_factory is MISSING]
        check_keys(value, field, ("type", *(f.name for f in init)), required=required)
        with _within(field):
            return cls(**{key: item for key, item in value.items() if key != "type"})

    def __reduce__(self) -> tuple:
        return (type(self), tuple(getattr(self, f.name) for f in fields(self) if f.init))


_REGISTRY: dict[str, type[CurrentField]] = {}
"""Current types by JSON ``"type"``, filled by ``CurrentField.__init_subclass__``."""

_WARNED: weakref.WeakSet[type] = weakref.WeakSet()
"""Classes whose missing compiled form has been warned about (once each)."""


def _register(cls: type[CurrentField], type_name: str) -> None:
    if not isinstance(type_name, str) or not type_name:
        raise ProblemError(f"type_name: expected a non-empty string, got {type_name!r}")
    known = _REGISTRY.get(type_name)
    if known is not None and (known.__module__, known.__qualname__) != (cls.__module__, cls.__qualname__):
        raise ProblemError(f"type_name: current type {type_name!r} is already registered by "
                           f"{known.__module__}.{known.__qualname__}")
    _REGISTRY[type_name] = cls
    cls.type_name = type_name


# ---------------------------------------------------------------- compiled terms


@dataclass(frozen=True, eq=False)
class LinearTerm:
    """c(x, y) = offset + gradient · [x, y], a term of :class:`KernelTerms`.

    Parameters
    ----------
    offset : array_like (2,)
        (u0, v0) at the origin, m/s.
    gradient : array_like (2, 2)
        ((du/dx, du/dy), (dv/dx, dv/dy)), 1/s.
    """

    offset: np.ndarray
    gradient: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", _readonly(finite_array(self.offset, "offset", shape=(2,))))
        object.__setattr__(self, "gradient",
                           _readonly(finite_array(self.gradient, "gradient", shape=(2, 2))))


@dataclass(frozen=True, eq=False)
class VortexTerm:
    """Lamb vortices (paper Eq. 8) in the coefficients the kernel evaluates, a term of
    :class:`KernelTerms`; :meth:`LambVortexField.coefficients` gives them.

    Parameters
    ----------
    center : array_like (k, 2)
        Vortex centres (x0, y0), metres.
    neg_inv_l2 : array_like (k,)
        −1/l² of each core radius l, 1/m² (negative).
    neg_coef : array_like (k,)
        −Γ/(2π) of each circulation Γ, m²/s.
    """

    center: np.ndarray
    neg_inv_l2: np.ndarray
    neg_coef: np.ndarray

    def __post_init__(self) -> None:
        center = finite_array(self.center, "center", shape=(None, 2))
        shape = (len(center),)
        neg_inv_l2 = finite_array(self.neg_inv_l2, "neg_inv_l2", shape=shape)
        if np.any(neg_inv_l2 >= 0.0):
            raise ProblemError("neg_inv_l2: must be < 0 (it is −1/l² of a core radius l)")
        object.__setattr__(self, "center", _readonly(center))
        object.__setattr__(self, "neg_inv_l2", _readonly(neg_inv_l2))
        object.__setattr__(self, "neg_coef", _readonly(finite_array(self.neg_coef, "neg_coef", shape=shape)))


@dataclass(frozen=True, eq=False)
class ScheduleTerm:
    """Σ_i w_i(t)·parts[i], with the weights of :class:`ScheduledCurrent`, a term of
    :class:`KernelTerms`.

    Parameters
    ----------
    times : array_like (n,)
        Strictly increasing switch times, seconds; part i is in effect from times[i].
    linear : bool
        Blend linearly between switch times (else switch instantaneously).
    parts : tuple of KernelTerms, length n
    """

    times: np.ndarray
    linear: bool
    parts: tuple[KernelTerms, ...]

    def __post_init__(self) -> None:
        parts = tuple(self.parts)
        times = finite_array(self.times, "times", shape=(len(parts),))
        if not parts or np.any(np.diff(times) <= 0):
            raise ProblemError("times: must be strictly increasing, one per part (at least one)")
        for i, part in enumerate(parts):
            if not isinstance(part, KernelTerms):
                raise ProblemError(f"parts[{i}]: expected KernelTerms, got {type(part).__name__}")
        object.__setattr__(self, "times", _readonly(times))
        object.__setattr__(self, "linear", bool(self.linear))
        object.__setattr__(self, "parts", parts)


@dataclass(frozen=True, eq=False)
class GridTerm:
    """A gridded field on (time, depth, y, x), a term of :class:`KernelTerms`.

    Linear in each axis between grid values (quadrilinear), clamped to the edge values
    outside, exactly as :class:`GridCurrent` interpolates. With three channels the third
    is the valid-data weight (1 in water, 0 in a NaN cell, whose u and v are stored as
    0): the velocity is the blend of the first two over the blend of the third, 0 where
    that is 0 (see :class:`GridCurrent`).

    Parameters
    ----------
    axes : tuple of four array_like
        Strictly increasing time (s), depth (m), y and x (m) coordinates; a time or depth
        axis of one value means the field does not vary along it.
    values : array_like (nt, nz, ny, nx, c)
        u, v (m/s) and, when c = 3, the valid-data weight.
    """

    axes: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    values: np.ndarray
    steps: np.ndarray = field(init=False, repr=False)

    _NAMES: ClassVar[tuple[str, ...]] = ("time", "depth", "y", "x")

    def __post_init__(self) -> None:
        axes = tuple(self.axes)
        if len(axes) != 4:
            raise ProblemError(f"axes: expected 4 (time, depth, y, x), got {len(axes)}")
        checked = []
        for name, axis in zip(self._NAMES, axes, strict=True):
            axis = finite_array(axis, name, shape=(None,))
            if axis.size < (2 if name in ("y", "x") else 1) or np.any(np.diff(axis) <= 0):
                raise ProblemError(f"{name}: must be strictly increasing")
            checked.append(_readonly(axis))
        values = np.asarray(self.values, dtype=float)
        shape = tuple(a.size for a in checked)
        if values.shape[:4] != shape or values.ndim != 5 or values.shape[4] not in (2, 3):
            raise ProblemError(f"values: expected shape {(*shape, '2 or 3')}, got {values.shape}")
        object.__setattr__(self, "axes", tuple(checked))
        object.__setattr__(self, "values", _readonly(values))
        object.__setattr__(self, "steps", _readonly([_uniform_step(a) for a in checked]))


@dataclass(frozen=True, eq=False)
class KernelTerms:
    """A current field as the compiled flight kernel evaluates it: the sum of ``terms``.

    The terms are added in their order (the kernel's sums round as the field's own do),
    each a :class:`LinearTerm`, :class:`VortexTerm`, :class:`GridTerm` or
    :class:`ScheduleTerm`. No terms: still water. ``a + b`` is the sum of two fields' terms.
    """

    terms: tuple[LinearTerm | VortexTerm | GridTerm | ScheduleTerm, ...] = ()

    def __post_init__(self) -> None:
        terms = tuple(self.terms)
        for i, term in enumerate(terms):
            if not isinstance(term, (LinearTerm, VortexTerm, GridTerm, ScheduleTerm)):
                raise ProblemError(f"terms[{i}]: expected a LinearTerm, VortexTerm, GridTerm or "
                                   f"ScheduleTerm, got {type(term).__name__}")
        object.__setattr__(self, "terms", terms)

    def __add__(self, other: KernelTerms) -> KernelTerms:
        if not isinstance(other, KernelTerms):
            return NotImplemented
        return KernelTerms(self.terms + other.terms)

    @staticmethod
    def total(parts: Sequence[KernelTerms | None]) -> KernelTerms | None:
        """The sum of the parts' terms in order, or ``None`` when some part has no compiled form."""
        if any(part is None for part in parts):
            return None
        return KernelTerms(tuple(term for part in parts for term in part.terms))


# --------------------------------------------------------------------------- helpers


def _points(xy: Any) -> np.ndarray:
    """``xy`` as a float array of shape (..., 2) (no copy when it already is one)."""
    xy = np.asarray(xy, dtype=float)
    if xy.shape[-1:] != (2,):
        raise ProblemError(f"xy: expected shape (..., 2), got {xy.shape}")
    return xy


def _times(t: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``t`` broadcast (without copying) to one time per point, seconds."""
    t = np.asarray(t, dtype=float)
    try:
        return np.broadcast_to(t, shape)
    except ValueError:
        raise ProblemError(f"t: shape {t.shape} does not broadcast to the points {shape}") from None


def _readonly(value: Any) -> np.ndarray:
    array = np.array(value, dtype=float)
    array.flags.writeable = False
    return array


@contextmanager
def _within(prefix: str) -> Iterator[None]:
    """Prefix the field path of errors raised by a constructor (``radius: ...``)."""
    try:
        yield
    except (ProblemError, DataError) as error:
        raise type(error)(f"{prefix}.{error}") from None


def _sequence(value: Any, field: str) -> Sequence:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
        raise ProblemError(f"{field}: expected a list, got {type(value).__name__}")
    return value


def _plain(value: Any) -> Any:
    """``value`` with tuples and arrays as (nested) lists, for JSON."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return [_plain(item) for item in value]
    return value


def _text(value: Any, field: str) -> str:
    if not isinstance(value, str) or not value:
        raise ProblemError(f"{field}: expected a non-empty string, got {value!r}")
    return value


MAX_CURRENT_SPEED = 20.0
"""Fastest current a field may hold, m/s: far above any ocean current (western
boundary currents reach about 2.5 m/s, the strongest tidal races about 8 m/s), so a
larger value is a unit or typing error, not water."""
MIN_VORTEX_RADIUS = 1.0
"""Smallest Lamb vortex core radius, metres: far below any ocean eddy (the smallest,
submesoscale ones are hundreds of metres across), and −1/l² stays finite."""
LAMB_PEAK_RADIUS = 1.12091
"""A Lamb vortex's speed Γ/(2πr)·(1 − exp(−r²/l²)) peaks at r ≈ 1.12091 l (Eq. 8)."""
LAMB_PEAK_FACTOR = (1.0 - math.exp(-(LAMB_PEAK_RADIUS**2))) / (2.0 * math.pi * LAMB_PEAK_RADIUS)
"""The peak speed is this × Γ / l."""


def _check_speed(speed: np.ndarray, field: str, error: type[Exception] = ProblemError) -> None:
    """Refuse speeds (m/s) above ``MAX_CURRENT_SPEED``."""
    fastest = float(np.max(speed, initial=0.0))
    if fastest > MAX_CURRENT_SPEED:
        raise error(f"{field}: current speed must be <= {MAX_CURRENT_SPEED:g} m/s, got {fastest:g}")


# ------------------------------------------------------------------ analytic fields


@dataclass(frozen=True)
class StillWater(CurrentField):
    """No current anywhere; its JSON form is ``null``."""

    def velocity(self, xy: np.ndarray, t: float | np.ndarray = 0.0) -> np.ndarray:
        return np.zeros(_points(xy).shape)

    @property
    def is_steady(self) -> bool:
        return True

    def to_dict(self) -> None:
        return None

    def kernel_terms(self) -> KernelTerms:
        return KernelTerms()


@dataclass(frozen=True)
class LinearCurrent(CurrentField, type_name="linear"):
    """c(x, y) = offset + gradient · [x, y]: uniform (zero gradient) or linear shear.

    Parameters
    ----------
    offset : (u0, v0)
        Current at the origin, m/s.
    gradient : ((du/dx, du/dy), (dv/dx, dv/dy))
        Spatial gradient, 1/s. Zero by default (a uniform current).
    """

    offset: tuple[float, float]
    gradient: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))
    _offset: np.ndarray = field(init=False, repr=False, compare=False)
    _gradient_t: np.ndarray = field(init=False, repr=False, compare=False)


    def __post_init__(self) -> None:
        offset = finite_array(self.offset, "offset", shape=(2,))
        _check_speed(np.hypot(*offset), "offset")
        gradient = finite_array(self.gradient, "gradient", shape=(2, 2))
        object.__setattr__(self, "offset", tuple(offset.tolist()))
        object.__setattr__(self, "gradient", tuple(map(tuple, gradient.tolist())))
        object.__setattr__(self, "_offset", _readonly(offset))
        object.__setattr__(self, "_gradient_t", _readonly(gradient.T))

    def velocity(self, xy: np.ndarray, t: float | np.ndarray = 0.0) -> np.ndarray:
        out = _points(xy) @ self._gradient_t
        out += self._offset
        return out

    @property
    def is_steady(self) -> bool:
        return True

    def kernel_terms(self) -> KernelTerms:
        return KernelTerms((LinearTerm(self._offset, self._gradient_t.T),))

    def to_dict(self) -> dict:
        return {"type": "linear", "offset": list(self.offset),
                "gradient": [list(row) for row in self.gradient]}

    @classmethod
    def from_dict(cls, value: Mapping, base_dir: str | Path | None = None,
                  field: str = "current") -> LinearCurrent:
        check_keys(value, field, ("type", "gradient"), required=("offset",))
        with _within(field):
            return cls(value["offset"], value.get("gradient", ((0.0, 0.0), (0.0, 0.0))))


@dataclass(frozen=True)
class LambVortex:
    """One viscous Lamb vortex (paper Eq. 8).

    Parameters
    ----------
    center : (x0, y0)
        Vortex centre, metres.
    strength : float
        Circulation Γ, m²/s; positive turns counter-clockwise (seen from above).
    radius : float
        Core radius l > 0, metres; the speed peaks at r ≈ 1.1209 l.
    """

    center: tuple[float, float]
    strength: float
    radius: float

    def __post_init__(self) -> None:
        center = finite_array(self.center, "center", shape=(2,))
        object.__setattr__(self, "center", tuple(center.tolist()))
        object.__setattr__(self, "strength", finite_number(self.strength, "strength"))
        object.__setattr__(self, "radius", positive(self.radius, "radius"))
        if self.radius < MIN_VORTEX_RADIUS:
            raise ProblemError(f"radius: must be >= {MIN_VORTEX_RADIUS:g} m, got {self.radius:g}")
        _check_speed(np.float64(abs(self.strength) * LAMB_PEAK_FACTOR / self.radius), "strength")

    def to_dict(self) -> dict:
        return {"center": list(self.center), "strength": self.strength, "radius": self.radius}


@dataclass(frozen=True)
class LambVortexField(CurrentField, type_name="lamb"):
    """Superposition of Lamb vortices (paper Eq. 8, after Garau et al. 2006).

    For each vortex, with r² = (x−x0)² + (y−y0)²::

        u = −Γ (y−y0) / (2π r²) · [1 − exp(−r²/l²)]
        v =  Γ (x−x0) / (2π r²) · [1 − exp(−r²/l²)]

    At a centre (r = 0) the velocity is its limit, 0. No vortices: still water.
    """

    vortices: tuple[LambVortex, ...]
    _center: np.ndarray = field(init=False, repr=False, compare=False)
    _neg_inv_l2: np.ndarray = field(init=False, repr=False, compare=False)
    _neg_coef: np.ndarray = field(init=False, repr=False, compare=False)


    def __post_init__(self) -> None:
        vortices = instances(self.vortices, LambVortex, "vortices")
        object.__setattr__(self, "vortices", vortices)
        object.__setattr__(self, "_center",
                           _readonly(np.reshape([v.center for v in vortices], (-1, 2))))
        object.__setattr__(self, "_neg_inv_l2", _readonly([-1.0 / v.radius**2 for v in vortices]))
        object.__setattr__(self, "_neg_coef",
                           _readonly([-v.strength / (2.0 * math.pi) for v in vortices]))

    def velocity(self, xy: np.ndarray, t: float | np.ndarray = 0.0) -> np.ndarray:
        xy = _points(xy)
        points = xy.reshape(-1, 2)
        x = points[:, 0]
        y = points[:, 1]
        u = np.zeros(x.shape)
        v = np.zeros(x.shape)
        # Eq. 8, superposed. A loop over the (few) vortices with in-place point arrays
        # is about twice as fast as broadcasting a (points x vortices) array, and
        # needs memory for the points only.
        for (x0, y0), neg_inv_l2, neg_coef in zip(self._center, self._neg_inv_l2,
                                                  self._neg_coef, strict=True):
            dx = x - x0
            dy = y - y0
            r2 = dx * dx
            r2 += dy * dy
            q = r2 * neg_inv_l2
            np.expm1(q, out=q)                       # exp(−r²/l²) − 1, exact for small r
            np.divide(q, r2, out=q, where=r2 > 0.0)  # at r = 0, q stays 0: Eq. 8's limit
            q *= neg_coef                            # Γ/(2π r²) · [1 − exp(−r²/l²)]
            dy *= q
            dx *= q
            u -= dy
            v += dx
        return np.stack((u, v), axis=-1).reshape(xy.shape)

    def coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The read-only arrays :meth:`velocity` evaluates Eq. 8 with, one entry per vortex.

        Returns
        -------
        center : ndarray (k, 2)
            Vortex centres (x0, y0), metres.
        neg_inv_l2 : ndarray (k,)
            −1/l², 1/m².
        neg_coef : ndarray (k,)
            −Γ/(2π), m²/s.
        """
        return self._center, self._neg_inv_l2, self._neg_coef

    def kernel_terms(self) -> KernelTerms:
        return KernelTerms((VortexTerm(*self.coefficients()),) if self.vortices else ())

    @property
    def is_steady(self) -> bool:
        return True

    def to_dict(self) -> dict:
        return {"type": "lamb", "vortices": [v.to_dict() for v in self.vortices]}

    @classmethod
    def from_dict(cls, value: Mapping, base_dir: str | Path | None = None,
                  field: str = "current") -> LambVortexField:
        check_keys(value, field, ("type",), required=("vortices",))
        vortices = []
        for i, item in enumerate(_sequence(value["vortices"], f"{field}.vortices")):
            path = f"{field}.vortices[{i}]"
            check_keys(mapping(item, path), path, (), required=("center", "strength", "radius"))
            with _within(path):
                vortices.append(LambVortex(item["center"], item["strength"], item["radius"]))
        return cls(tuple(vortices))


# ------------------------------------------------------------------- gridded fields


def _uniform_step(grid: np.ndarray) -> float:
    """The spacing of an evenly spaced axis (located by index arithmetic), else 0.

    0 also for an axis of one value. Uneven axes are located by binary search.
    """
    if grid.size < 2:
        return 0.0
    spacing = np.diff(grid)
    return float(spacing[0]) if np.allclose(spacing, spacing[0], rtol=1e-9, atol=0.0) else 0.0


@dataclass(frozen=True)
class _Axis:
    """A strictly increasing grid coordinate that locates values for interpolation.

    Uniform grids (the usual projected model grid) use index arithmetic, about 25x
    faster than the binary search that non-uniform grids need.
    """

    grid: np.ndarray
    _spacing: np.ndarray = field(init=False, repr=False)
    _step: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_spacing", _readonly(np.diff(self.grid)))
        object.__setattr__(self, "_step", _uniform_step(self.grid))

    def locate(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell index i and weight w in [0, 1] of each of the 1-D ``values``.

        Values outside the grid get w = 0 or 1 in the edge cell: the edge value.
        """
        last = self.grid.size - 2
        if self._step:
            w = values - self.grid[0]
            w /= self._step
            i = np.floor(w)
            np.clip(i, 0, last, out=i)
            w -= i
            i = np.nan_to_num(i, copy=False).astype(np.intp)  # NaN in: cell 0, w NaN out
        else:
            i = np.searchsorted(self.grid, values, side="right") - 1
            np.clip(i, 0, last, out=i)
            w = values - self.grid[i]
            w /= self._spacing[i]
        np.clip(w, 0.0, 1.0, out=w)
        return i, w


_SPEED_UNITS = {"m/s": 1.0, "ms-1": 1.0, "cm/s": 0.01, "cms-1": 0.01}
_LENGTH_UNITS = {"m", "meter", "meters", "metre", "metres"}
_DEGREE_UNITS = {
    "x": {"degrees_east", "degree_east", "degrees_e", "degree_e", "degreese", "degreee"},
    "y": {"degrees_north", "degree_north", "degrees_n", "degree_n", "degreesn", "degreen"},
}
_TIME_UNITS = {
    **dict.fromkeys(("s", "sec", "secs", "second", "seconds"), 1.0),
    **dict.fromkeys(("min", "mins", "minute", "minutes"), 60.0),
    **dict.fromkeys(("h", "hr", "hrs", "hour", "hours"), 3600.0),
    **dict.fromkeys(("d", "day", "days"), 86400.0),
}
_STANDARD_NAMES = {
    "u": ("eastward_sea_water_velocity", "surface_eastward_sea_water_velocity"),
    "v": ("northward_sea_water_velocity", "surface_northward_sea_water_velocity"),
}
"""CF standard names that identify the velocity components when they are not named."""
_CF_AXES = {"x": ("X", "longitude"), "y": ("Y", "latitude"), "depth": ("Z", "vertical"),
            "time": ("T", "time")}
"""cf-xarray's axis and coordinate keys that identify each grid axis when it is not named."""
_STANDARD_CALENDARS = {"standard", "gregorian", "proleptic_gregorian"}


def _speed_scale(units: str, field: str) -> float:
    """Factor to m/s of a CF/UDUNITS speed spelling (``m s-1``, ``cm/s``, ...)."""
    text = units.strip().lower()
    text = re.sub(r"\bcenti(meters?|metres?)\b", "cm", text)
    text = re.sub(r"\b(meters?|metres?)\b", "m", text)
    text = re.sub(r"\b(seconds?|secs?)\b", "s", text)
    text = re.sub(r"\bper\b", "/", text)
    text = re.sub(r"[\s.*^·_]", "", text)
    if text not in _SPEED_UNITS:
        raise DataError(f"{field}: units {units!r} are not m/s")
    return _SPEED_UNITS[text]


def _time_units(units: str, field: str) -> tuple[float, np.datetime64 | None]:
    """Factor to seconds of ``seconds`` / ``hours since <epoch>``, and the epoch (UTC) if any."""
    match = re.fullmatch(r"\s*(\w+)(?:\s+since\s+(.*))?", units.lower())
    if match is None or match.group(1) not in _TIME_UNITS:
        raise DataError(f"{field}: units {units!r} are not seconds, minutes, hours or days")
    epoch = None
    if match.group(2) is not None:
        epoch = _instant(match.group(2), field, f"the epoch of units {units!r}")
    return _TIME_UNITS[match.group(1)], epoch


def _instant(text: str, field: str, what: str) -> np.datetime64:
    """A CF/ISO 8601 date-time (``1950-01-01``, ``1970-01-01 00:00:00``, ``...T12:00Z``), UTC."""
    cleaned = re.sub(r"(?i)\s*(z|utc|gmt|\+00:?00)$", "", text.strip()).replace(" ", "T", 1)
    try:
        return np.datetime64(cleaned, "us")
    except ValueError:
        raise DataError(f"{field}: {what}, {text!r}, is not a date-time "
                        "(YYYY-MM-DD[THH:MM:SS], UTC)") from None


def _length_kind(units: str | None, field: str) -> str:
    """``"m"`` or ``"deg"`` for a coordinate's units (no units: metres)."""
    if units is None:
        return "m"
    text = units.strip().lower()
    if text.startswith("deg"):
        return "deg"
    if text not in _LENGTH_UNITS:
        raise DataError(f"{field}: units {units!r} are not metres")
    return "m"


def _check_degrees(units: dict[str, str], request: _GridRequest) -> None:
    """x in degrees east and y in degrees north, with an origin to map them from."""
    for key in ("x", "y"):
        if request.origin is None and request.frame is None:
            raise DataError(f"{request.field}.{key}: units {units[key]!r} are geographic; project "
                            "the grid to metres (x east, y north) first, or give \"origin_lonlat\": "
                            "[lon0, lat0] to map it to the local frame there")
        if units[key].strip().lower() not in _DEGREE_UNITS[key]:
            raise DataError(f"{request.field}.{key}: units {units[key]!r} are not degrees "
                            f"{'east' if key == 'x' else 'north'}")


@dataclass(frozen=True, eq=False)
class GridCurrent(CurrentField, type_name="grid"):
    """A gridded current, linear between grid values in x, y, depth and time.

    Built from arrays, or from a NetCDF file with :meth:`from_dict` (the ``"grid"``
    form). Decreasing coordinates are flipped to increasing at construction. Outside
    the grid the field takes its nearest edge value (clamping), in space, depth and
    time: before the first time the first map applies, after the last the last one;
    above the shallowest level that level's value.

    NaN cells are missing data (land, or below the sea floor): a point takes the blend
    of its valid corners with their weights renormalised to one, and still water where
    no corner is valid (``docs/physics.md``, "Gridded currents"). Without NaN cells
    this is plain bilinear (quadrilinear) interpolation.

    Parameters
    ----------
    x, y : array_like, shape (nx,), (ny,)
        Strictly monotonic cell-centre coordinates, metres; at least 2 each.
    u, v : array_like, shape ([nt,] [nz,] ny, nx)
        East and north velocity, m/s, finite or NaN (missing); the time axis first and
        the depth axis next, each present when its coordinate is given.
    time : array_like, shape (nt,), optional
        Strictly monotonic times, seconds on the mission clock (a time-varying field).
    source : tuple of (key, value) pairs, optional
        The JSON form the field was read from (returned by ``to_dict``).
    depth : array_like, shape (nz,), optional
        Strictly monotonic depths, metres, positive down (a field that varies with depth).
    """

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    time: np.ndarray | None = None
    source: tuple[tuple[str, Any], ...] | None = None
    depth: np.ndarray | None = None
    _axes: tuple[_Axis, ...] = field(init=False, repr=False)
    _values: np.ndarray = field(init=False, repr=False)
    _flat: np.ndarray = field(init=False, repr=False)
    _term: list = field(init=False, repr=False)

    _KEYS: ClassVar[tuple[str, ...]] = ("u", "v", "x", "y")

    def __post_init__(self) -> None:
        names = [name for name in ("time", "depth", "y", "x") if getattr(self, name) is not None]
        axes = [finite_array(getattr(self, name), name, shape=(None,)) for name in names]
        shape = tuple(a.size for a in axes)
        data = []
        for name in ("u", "v"):
            values = np.array(getattr(self, name), dtype=float)
            if values.shape != shape:
                raise ProblemError(f"{name}: expected shape {shape} from "
                                   f"({', '.join(names)}), got {values.shape}")
            if np.isinf(values).any():
                raise DataError(f"{name}: {int(np.count_nonzero(np.isinf(values)))} infinite cells")
            data.append(values)
        stacked = np.stack(data, axis=-1)
        for dim, (name, axis) in enumerate(zip(names, axes, strict=True)):
            steps = np.diff(axis)
            if axis.size < 2 or not (np.all(steps > 0) or np.all(steps < 0)):
                raise ProblemError(f"{name}: must be strictly monotonic with at least 2 values")
            if steps[0] < 0:
                axes[dim] = axis[::-1]
                stacked = np.flip(stacked, axis=dim)
        stacked = _readonly(stacked)
        for name, axis in zip(names, axes, strict=True):
            object.__setattr__(self, name, _readonly(axis))
        object.__setattr__(self, "u", stacked[..., 0])
        object.__setattr__(self, "v", stacked[..., 1])
        values = stacked.reshape((*self._full_shape(), 2))
        missing = np.isnan(values).any(axis=-1)
        if missing.any():  # u and v 0 where missing, and the valid-data weight
            values = np.concatenate([np.where(missing[..., None], 0.0, values),
                                     (~missing)[..., None].astype(float)], axis=-1)
            values = _readonly(values)
        object.__setattr__(self, "_axes", tuple(_Axis(getattr(self, name)) for name in names))
        object.__setattr__(self, "_values", values)
        object.__setattr__(self, "_flat", values.reshape(-1, values.shape[-1]))
        object.__setattr__(self, "_term", [])
        if self.source is not None:
            object.__setattr__(self, "source", tuple((str(k), v) for k, v in self.source))

    def _full_shape(self) -> tuple[int, int, int, int]:
        """(nt, nz, ny, nx), 1 for an absent time or depth axis."""
        return (1 if self.time is None else self.time.size, 1 if self.depth is None else self.depth.size,
                self.y.size, self.x.size)

    def velocity(self, xy: np.ndarray, t: float | np.ndarray = 0.0,
                 depth: float | np.ndarray | None = None) -> np.ndarray:
        """Velocity at ``xy`` (m) and times ``t`` (s); ``depth`` (m, positive down) where
        the field varies with depth (``None``: the surface)."""
        xy = _points(xy)
        points = xy.reshape(-1, 2)
        nz, ny, nx = self._full_shape()[1:]
        plane = ny * nx
        i, wx = self._axes[-1].locate(points[:, 0])
        j, wy = self._axes[-2].locate(points[:, 1])
        base = j * nx
        base += i
        wx = wx[:, None]
        wy = wy[:, None]
        wz = None
        if self.depth is not None:
            z = np.zeros(len(points)) if depth is None else _times(depth, xy.shape[:-1]).reshape(-1)
            kz, wz = self._axes[-3].locate(z)
            base += kz * plane
            wz = wz[:, None]
        if self.time is None:
            out = self._in_level(base, nx, plane, wx, wy, wz)
        else:
            k, wt = self._axes[0].locate(_times(t, xy.shape[:-1]).reshape(-1))
            base += k * (nz * plane)
            out = self._in_level(base, nx, plane, wx, wy, wz)
            base += nz * plane
            out += wt[:, None] * (self._in_level(base, nx, plane, wx, wy, wz) - out)
        if out.shape[1] == 3:  # renormalise over the valid corners; none valid: still water
            weight = out[:, 2:]
            out = np.divide(out[:, :2], weight, out=np.zeros((len(out), 2)), where=~(weight <= 0.0))
        return out.reshape(xy.shape)

    def _in_level(self, base: np.ndarray, nx: int, plane: int, wx: np.ndarray, wy: np.ndarray,
                  wz: np.ndarray | None) -> np.ndarray:
        """Bilinear at depth level ``base``, blended with the next level by ``wz`` (if any)."""
        out = self._bilinear(base, nx, wx, wy)
        if wz is not None:
            out += wz * (self._bilinear(base + plane, nx, wx, wy) - out)
        return out

    def _bilinear(self, base: np.ndarray, nx: int, wx: np.ndarray, wy: np.ndarray,
                  ) -> np.ndarray:
        """Bilinear blend of the four cell corners at flat indices base, +1, +nx, +nx+1."""
        flat = self._flat
        low = np.take(flat, base, axis=0)
        low += wx * (np.take(flat, base + 1, axis=0) - low)
        high = np.take(flat, base + nx, axis=0)
        high += wx * (np.take(flat, base + (nx + 1), axis=0) - high)
        high -= low
        high *= wy
        high += low
        return high

    @property
    def is_steady(self) -> bool:
        return self.time is None

    @property
    def varies_with_depth(self) -> bool:
        return self.depth is not None

    def kernel_terms(self) -> KernelTerms:
        """One :class:`GridTerm`: the kernel interpolates as :meth:`velocity` does.

        Its cell search, quadrilinear blend and renormalisation over valid corners are
        this method's, in the same order; the numbers agree to rounding (fused
        multiply-adds).
        """
        if not self._term:
            zero = np.zeros(1)
            axes = (zero if self.time is None else self.time, zero if self.depth is None else self.depth,
                    self.y, self.x)
            self._term.append(GridTerm(axes, self._values))
        return KernelTerms((self._term[0],))

    def to_dict(self) -> dict:
        if self.source is None:
            raise ProblemError("current: a GridCurrent built from arrays has no JSON form; "
                               "write it to NetCDF and use the \"grid\" form")
        return dict(self.source)

    @classmethod
    def from_dict(cls, value: Mapping, base_dir: str | Path | None = None,
                  field: str = "current") -> GridCurrent:
        """Read the ``"grid"`` form: ``{"type": "grid", "path": "file.nc", "u": ..., "v": ...,
        "x": ..., "y": ..., "time": ..., "depth": ..., "origin_lonlat": [lon0, lat0],
        "projection": {...}, "time_origin": "2024-05-01T00:00:00", "fill_nan": null}``.

        A relative ``path`` is resolved against ``base_dir`` (the problem file's
        directory). Each of ``u``, ``v``, ``x``, ``y`` names a variable; when not given,
        the variable of that name (``"u"``, ...) if the file has one, else the one that
        CF metadata identifies (read by cf-xarray): u and v by their standard names
        (``eastward_sea_water_velocity``, ``northward_sea_water_velocity``), x and y as
        the X/Y axes or longitude/latitude. ``time`` and ``depth`` name a coordinate,
        ``null`` for none; when not given, the T or Z axis that CF metadata identifies
        among the velocity's dimensions, if any. Times are in seconds, minutes, hours or
        days, optionally ``since`` an epoch; t = 0 on the mission clock is
        ``time_origin`` (an ISO 8601 UTC date-time, or ``"first"``: the file's first
        time), else the epoch. Depths are metres, positive down (a ``positive: up``
        axis is negated). Length-1 extra dimensions (a single depth level) are dropped.

        x and y in degrees (``degrees_east``/``degrees_north``) need ``origin_lonlat`` or
        ``projection``. With ``origin_lonlat`` (or an ``equirectangular`` projection) they
        are mapped to metres by the equirectangular local tangent plane there
        (``riimpii.models.coastline.LocalTangentProjection``), the frame of the shipped
        coast. A ``transverse_mercator`` projection (the frame of a region's map, which a
        region scenario writes here) resamples the field once, at load, on a regular x/y
        grid of that frame and turns its east/north components into the frame's axes by
        the meridian convergence (:func:`_resample_in_frame`). A metric grid's metres are
        taken to be in the frame already. ``fill_nan`` replaces NaN cells; without it
        they are missing data (land).
        """
        check_keys(value, field, ("type", *cls._KEYS, "time", "depth", "fill_nan", "origin_lonlat",
                                  "projection", "time_origin"), required=("path",))
        names: dict[str, str | None] = {}
        for key in (*cls._KEYS, "time", "depth"):
            given = value.get(key)
            names[key] = None if given is None else _text(given, f"{field}.{key}")
        fill = value.get("fill_nan")
        if fill is not None:
            fill = finite_number(fill, f"{field}.fill_nan")
        origin = value.get("origin_lonlat")
        if origin is not None:
            origin = finite_array(origin, f"{field}.origin_lonlat", shape=(2,))
            if not (-180.0 <= origin[0] <= 360.0 and -90.0 < origin[1] < 90.0):
                raise ProblemError(f"{field}.origin_lonlat: expected [lon, lat] in degrees with "
                                   f"-180 <= lon <= 360 and -90 < lat < 90, got {origin.tolist()}")
        frame = _grid_frame(value.get("projection"), origin, field)
        time_origin = value.get("time_origin")
        if time_origin is not None:
            time_origin = _text(time_origin, f"{field}.time_origin")
        shown = _text(value["path"], f"{field}.path")
        path = Path(base_dir or ".") / shown
        request = _GridRequest(names, [key for key in ("time", "depth") if key in value], origin,
                               time_origin, field, shown, frame)
        arrays = _read_netcdf(path, request)
        if fill is not None:
            for key in ("u", "v"):
                arrays[key][np.isnan(arrays[key])] = fill
        _check_speed(np.hypot(arrays["u"], arrays["v"]), f"{field}.u", DataError)
        with _within(field):
            return cls(**arrays, source=tuple(value.items()))


@dataclass(frozen=True)
class _GridRequest:
    """What a ``"grid"`` entry asks of its file: variable names (``None``: find them),
    the axes named explicitly (``explicit``: ``null`` there means none), the lon/lat
    origin and t = 0, the field path and file name for messages, and the frame (its
    ``projection``) a lon/lat grid is mapped into."""

    names: dict[str, str | None]
    explicit: list[str]
    origin: np.ndarray | None
    time_origin: str | None
    field: str
    shown: str
    frame: Any = None


def _read_netcdf(path: Path, request: _GridRequest) -> dict[str, np.ndarray | None]:
    """Load u, v, x, y (and time, depth) of a NetCDF file or a Zarr store (a folder) into
    numpy, checking names and units."""
    field, shown = request.field, request.shown
    try:
        import xarray
    except ImportError:
        raise DataError(f"{field}.path: reading NetCDF needs xarray; "
                        "pip install 'riimpii[netcdf]'") from None
    if not path.exists():
        raise DataError(f"{field}.path: file {shown!r} not found (looked for {str(path)!r})")
    if path.is_dir():
        try:
            import zarr  # noqa: F401  (xarray's Zarr backend)
        except ImportError:
            raise DataError(f"{field}.path: {shown!r} is a folder, read as a Zarr store, which needs "
                            "zarr; pip install 'riimpii[netcdf]'") from None
        form, opener = "a Zarr store", xarray.open_zarr
    else:
        check_input_file(path, f"{field}.path: cannot read {shown!r}")
        form, opener = "NetCDF", xarray.open_dataset
    try:
        dataset = opener(path, decode_times=False, decode_timedelta=False)
    except Exception as error:  # any backend failure is one user-facing line
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise DataError(f"{field}.path: cannot read {shown!r} as {form}: {reason}") from None
    with dataset:
        return _grid_arrays(dataset, request)


def _grid_arrays(dataset: Any, request: _GridRequest) -> dict[str, np.ndarray | None]:
    """The arrays of :class:`GridCurrent` from an open xarray dataset."""
    field, shown = request.field, request.shown
    speeds = {key: _velocity_variable(dataset, key, request) for key in ("u", "v")}
    dims = speeds["u"].dims
    arrays: dict[str, np.ndarray | None] = {"time": None, "depth": None}
    axis_dims: dict[str, str] = {}
    kinds: dict[str, str] = {}
    degrees: dict[str, str] = {}
    seen: set[str] = set()
    for key in ("x", "y", "time", "depth"):
        name = _axis_name(dataset, key, dims, request)
        if name is None:
            continue
        var = _variable(dataset, name, f"{field}.{key}", shown)
        if var.ndim != 1:
            raise DataError(f"{field}.{key}: coordinate {name!r} must be 1-D, "
                            f"has dimensions {var.dims}")
        if not np.issubdtype(var.dtype, np.number):
            raise DataError(f"{field}.{key}: coordinate {name!r} is not numeric")
        seen.add(key)
        if key in ("time", "depth") and var.size == 1 and key not in request.explicit:
            continue  # a single level or frame: the field does not vary along it
        values = np.asarray(var.values, dtype=float)
        units = var.attrs.get("units")
        if key == "time":
            values = _clock_seconds(values, var.attrs, request)
        elif key == "depth":
            if units is not None and str(units).strip().lower() not in _LENGTH_UNITS:
                raise DataError(f"{field}.depth: units {str(units)!r} are not metres")
            if str(var.attrs.get("positive", "down")).strip().lower() == "up":
                values = -values
        else:
            kinds[key] = _length_kind(None if units is None else str(units), f"{field}.{key}")
            degrees[key] = str(units)
        arrays[key] = values
        axis_dims[key] = var.dims[0]
    order = [axis_dims[key] for key in ("time", "depth", "y", "x") if key in axis_dims]
    if request.time_origin is not None and "time" not in seen:
        raise DataError(f"{field}.time_origin: the grid in {shown!r} has no time axis")
    if "deg" in kinds.values():
        if set(kinds.values()) != {"deg"}:
            raise DataError(f"{field}.x: x and y must both be metres or both degrees "
                            f"(x in {degrees['x']!r}, y in {degrees['y']!r})")
        _check_degrees(degrees, request)
        if not _transverse(request.frame):
            arrays["x"], arrays["y"] = _lonlat_to_metres(arrays["x"], arrays["y"], request)
    elif request.origin is not None:
        raise DataError(f"{field}.origin_lonlat: the grid's x and y are metres; "
                        "origin_lonlat is for a grid in degrees")
    for key, var in speeds.items():
        var = var.squeeze([d for d in var.dims if d not in order and var.sizes[d] == 1])
        if set(var.dims) != set(order) or var.ndim != len(order):
            raise DataError(f"{field}.{key}: dimensions {var.dims} of {var.name!r} must "
                            f"be {tuple(order)} (set \"time\" for a time dimension)")
        units = var.attrs.get("units")
        scale = 1.0 if units is None else _speed_scale(str(units), f"{field}.{key}")
        arrays[key] = np.asarray(var.transpose(*order).values, dtype=float) * scale
    if "deg" in kinds.values() and _transverse(request.frame):
        return _resample_in_frame(arrays, request)
    return arrays


def _velocity_variable(dataset: Any, key: str, request: _GridRequest) -> Any:
    """u or v: by its given name, else ``key`` itself, else by CF standard name."""
    field, shown = f"{request.field}.{key}", request.shown
    name = request.names[key]
    if name is not None or key in dataset.variables:
        return _variable(dataset, name or key, field, shown)
    found = [str(var) for standard in _STANDARD_NAMES[key]
             for var in _cf(dataset).standard_names.get(standard, ())]
    if not found:
        known = ", ".join(sorted(map(str, dataset.variables)))
        raise DataError(f"{field}: variable {key!r} not in file {shown!r}, nor one with "
                        f"standard_name {_STANDARD_NAMES[key][0]!r} (has: {known})")
    return dataset[found[0]]


def _axis_name(dataset: Any, key: str, dims: tuple, request: _GridRequest) -> str | None:
    """The coordinate of grid axis ``key``: given, else by name (x, y) or CF metadata."""
    if key in request.explicit:
        return request.names[key]
    if key in ("x", "y") and key in dataset.variables:
        return key
    cf = _cf(dataset)
    axis, coordinate = _CF_AXES[key]
    candidates = [*cf.axes.get(axis, ()), *cf.coordinates.get(coordinate, ())]
    if key == "time":  # a coordinate in "<units> since <epoch>" is a time axis (CF §4.4)
        candidates += [str(name) for name, var in dataset.coords.items()
                       if " since " in str(var.attrs.get("units", ""))]
    for name in candidates:
        if name in dims:
            return str(name)
    if key in ("x", "y"):
        return key  # reported as missing by the caller
    return None


def _cf(dataset: Any) -> Any:
    """The dataset's cf-xarray accessor (CF axes, coordinates and standard names)."""
    try:
        import cf_xarray  # noqa: F401  (registers the .cf accessor)
    except ImportError:
        raise DataError("current: finding variables by CF metadata needs cf-xarray; "
                        "pip install 'riimpii[netcdf]', or name them (u, v, x, y)") from None
    return dataset.cf


def _clock_seconds(values: np.ndarray, attrs: Mapping, request: _GridRequest) -> np.ndarray:
    """A time coordinate as seconds on the mission clock (t = 0 at ``time_origin`` or the epoch)."""
    field = f"{request.field}.time"
    units = attrs.get("units")
    if units is None:
        scale, epoch = 1.0, None
    else:
        scale, epoch = _time_units(str(units), field)
    seconds = values * scale
    origin = request.time_origin
    if origin is None:
        return seconds
    if origin == "first":
        return seconds - seconds.min(initial=np.inf)
    if epoch is None:
        raise DataError(f"{field}: time_origin needs units '<unit> since <epoch>', got {units!r}")
    calendar = str(attrs.get("calendar", "standard")).strip().lower()
    if calendar not in _STANDARD_CALENDARS:
        raise DataError(f"{field}: calendar {calendar!r} is not the standard one; "
                        "time_origin needs a standard calendar (or give \"first\")")
    start = _instant(origin, f"{request.field}.time_origin", "the time origin")
    offset = (start - epoch) / np.timedelta64(1, "us") * 1e-6
    return seconds - offset


def _lonlat_to_metres(lon: np.ndarray, lat: np.ndarray, request: _GridRequest,
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Longitudes and latitudes (degrees) as x and y metres in the tangent plane at the origin."""
    from riimpii.models.coastline import LocalTangentProjection

    lon0, lat0 = request.origin if request.origin is not None else (request.frame.lon0, request.frame.lat0)
    if np.any(np.abs(lat) >= 90.0):
        raise DataError(f"{request.field}.y: latitudes must be within (-90, 90)")
    east = (lon - lon0 + 180.0) % 360.0 - 180.0  # the nearest way round
    projection = LocalTangentProjection(float(lon0), float(lat0))
    x, _ = projection.forward(lon0 + east, np.full_like(east, lat0))
    _, y = projection.forward(np.full_like(lat, lon0), lat)
    return x, y


RESAMPLE_GROWTH = 4.0
"""A lon/lat grid resampled in a transverse Mercator frame gets at most this many times
its nodes (its spacing is widened when the finest source spacing would give more)."""
RESAMPLE_REACH = 1_000_000.0
"""Metres: a lon/lat grid resampled in a transverse Mercator frame keeps the rows and
columns within this distance north, south, east and west of the frame's origin, and one
beyond each side, so that a basin-wide or global file serves a region (whose windows are
at most 200 km)."""


def _grid_frame(value: Any, origin: np.ndarray | None, field: str) -> Any:
    """The frame of a ``"grid"`` entry's ``projection`` (``None`` when absent); a given
    ``origin_lonlat`` must be the frame's origin."""
    if value is None:
        return None
    from riimpii.models.projection import as_projection

    frame = as_projection(value, f"{field}.projection")
    east = None if origin is None else (origin[0] - frame.lon0 + 180.0) % 360.0 - 180.0  # 0–360 too
    if origin is not None and not np.allclose([east, origin[1] - frame.lat0], 0.0, rtol=0.0, atol=1e-9):
        raise ProblemError(f"{field}.origin_lonlat: {origin.tolist()} is not the origin of the grid's "
                           f"projection {[frame.lon0, frame.lat0]}")
    return frame


def _transverse(frame: Any) -> bool:
    from riimpii.models.projection import TransverseMercator

    return isinstance(frame, TransverseMercator)


def _resample_in_frame(arrays: dict[str, Any], request: _GridRequest) -> dict[str, Any]:
    """A lon/lat grid as a regular x/y grid of the transverse Mercator ``request.frame``.

    The image of a lon/lat grid is curved, so the field is resampled once: the source
    is cut to :data:`RESAMPLE_REACH` around the frame's origin, and the target grid
    spans the box holding the cut's image, at the source's finest spacing in
    metres (at most :data:`RESAMPLE_GROWTH` times the nodes); each target node reads
    the source bilinearly at its own lon/lat (scipy's ``RegularGridInterpolator``,
    clamped to the source's edges as :class:`GridCurrent` clamps), renormalised over
    the valid (non-NaN) source corners as :meth:`GridCurrent.velocity` does. The east
    and north components are then turned by the meridian convergence γ at the node
    (:meth:`~riimpii.models.projection.TransverseMercator.convergence`):
    u_x = u_e cos γ − v_n sin γ, u_y = u_e sin γ + v_n cos γ. Speeds are not scaled by
    the frame's scale factor (below 1.3·10⁻⁴ within 100 km of the centre).
    """
    from scipy.interpolate import RegularGridInterpolator

    from riimpii.models.coastline import EARTH_RADIUS
    from riimpii.models.projection import projected_extent

    frame, field = request.frame, request.field
    lon = frame.lon0 + (arrays["x"] - frame.lon0 + 180.0) % 360.0 - 180.0  # the nearest way round
    lat = arrays["y"]
    if np.any(np.abs(lat) >= 90.0):
        raise DataError(f"{field}.y: latitudes must be within (-90, 90)")
    for key, axis in (("x", lon), ("y", lat)):
        if len(np.unique(axis)) != len(axis):
            raise DataError(f"{field}.{key}: coordinate values must be distinct")
    half_lat = math.degrees(RESAMPLE_REACH / EARTH_RADIUS)
    widest = math.cos(math.radians(min(abs(frame.lat0) + half_lat, 89.0)))
    half_lon = math.degrees(RESAMPLE_REACH / (EARTH_RADIUS * widest))
    by_lon, by_lat = np.argsort(lon), np.argsort(lat)
    cut = []
    for key, axis, order, centre, half, name in (("x", lon, by_lon, frame.lon0, half_lon, "longitudes"),
                                                 ("y", lat, by_lat, frame.lat0, half_lat, "latitudes")):
        ordered = axis[order]
        low = max(int(np.searchsorted(ordered, centre - half, side="right")) - 1, 0)
        high = min(int(np.searchsorted(ordered, centre + half, side="left")) + 1, len(ordered))
        if high - low < 2:
            raise DataError(f"{field}.{key}: a grid mapped into a transverse Mercator frame needs two "
                            f"or more {name} within {RESAMPLE_REACH / 1000:g} km of the frame's origin "
                            f"{[frame.lon0, frame.lat0]} and one beyond")
        cut.append(order[low:high])
    by_lon, by_lat = cut
    lon, lat = lon[by_lon], lat[by_lat]
    speeds = np.stack([arrays["u"], arrays["v"]])[..., by_lat, :][..., by_lon]  # (2, ..., ny, nx)
    gx, gy = frame.forward(*np.meshgrid(lon, lat))
    dx = float(np.hypot(np.diff(gx, axis=1), np.diff(gy, axis=1)).min())
    dy = float(np.hypot(np.diff(gx, axis=0), np.diff(gy, axis=0)).min())
    xmin, ymin, xmax, ymax = projected_extent((lon[0], lat[0], lon[-1], lat[-1]), frame, 65)

    def counts(dx: float, dy: float) -> tuple[int, int]:
        return int(np.ceil((xmax - xmin) / dx - 1e-9)) + 1, int(np.ceil((ymax - ymin) / dy - 1e-9)) + 1

    nx, ny = counts(dx, dy)
    growth = nx * ny / (len(lon) * len(lat))
    if growth > RESAMPLE_GROWTH:
        widen = math.sqrt(growth / RESAMPLE_GROWTH)
        dx, dy = dx * widen, dy * widen
        nx, ny = counts(dx, dy)
    x, y = xmin + dx * np.arange(nx), ymin + dy * np.arange(ny)
    node_lon, node_lat = frame.inverse(*np.meshgrid(x, y))
    node_lon = frame.lon0 + (node_lon - frame.lon0 + 180.0) % 360.0 - 180.0
    nodes = np.column_stack([np.clip(node_lat.ravel(), lat[0], lat[-1]),
                             np.clip(node_lon.ravel(), lon[0], lon[-1])])
    valid = np.isfinite(speeds).all(axis=0)
    values = np.concatenate([np.where(valid, speeds, 0.0), valid[None].astype(float)])
    lead = values.shape[1:-2]
    table = np.moveaxis(values.reshape(-1, len(lat), len(lon)), 0, -1)
    sampled = RegularGridInterpolator((lat, lon), table, method="linear")(nodes)
    sampled = np.moveaxis(sampled, -1, 0).reshape(3, *lead, ny, nx)
    weight = sampled[2]
    east = np.divide(sampled[0], weight, out=np.full(weight.shape, np.nan), where=weight > 0.0)
    north = np.divide(sampled[1], weight, out=np.full(weight.shape, np.nan), where=weight > 0.0)
    gamma = frame.convergence(node_lon, node_lat)
    cos, sin = np.cos(gamma), np.sin(gamma)
    return {**arrays, "x": x, "y": y, "u": east * cos - north * sin, "v": east * sin + north * cos}


def _variable(dataset: Any, name: str, field: str, shown: str) -> Any:
    if name not in dataset.variables:
        known = ", ".join(sorted(map(str, dataset.variables)))
        raise DataError(f"{field}: variable {name!r} not in file {shown!r} (has: {known})")
    return dataset[name]


# ------------------------------------------------------------------ composed fields


@dataclass(frozen=True)
class ScheduledCurrent(CurrentField, type_name="schedule"):
    """Current maps taking effect at given times (the paper's current-map updates).

    Field i is in effect from ``times[i]`` (seconds); the first also applies before
    ``times[0]``, the last after ``times[-1]``. With ``interpolation="step"`` the switch
    is instantaneous (at exactly ``times[i]`` field i applies); with ``"linear"`` the
    field blends linearly from map i to map i+1 over [times[i], times[i+1]].
    """

    fields: tuple[CurrentField, ...]
    times: tuple[float, ...]
    interpolation: str = "step"
    _times: np.ndarray = field(init=False, repr=False, compare=False)

    _MODES: ClassVar[tuple[str, ...]] = ("step", "linear")

    def __post_init__(self) -> None:
        subfields = _field_tuple(self.fields)
        if not subfields:
            raise ProblemError("fields: needs at least one current field")
        times = finite_array(self.times, "times", shape=(len(subfields),))
        if np.any(np.diff(times) <= 0):
            raise ProblemError("times: must be strictly increasing")
        if self.interpolation not in self._MODES:
            raise ProblemError(f"interpolation: must be one of {', '.join(self._MODES)}, "
                               f"got {self.interpolation!r}")
        object.__setattr__(self, "fields", subfields)
        object.__setattr__(self, "times", tuple(times.tolist()))
        object.__setattr__(self, "_times", _readonly(times))

    def _weights(self, t: np.ndarray) -> np.ndarray:
        """Weight of each field at each time, shape (n_fields, *t.shape)."""
        n = len(self.fields)
        if self.interpolation == "linear":
            eye = np.eye(n)
            return np.stack([np.interp(t, self._times, row) for row in eye])
        index = np.searchsorted(self._times, t, side="right") - 1
        return (np.maximum(index, 0) == np.arange(n).reshape((n,) + (1,) * t.ndim)).astype(float)

    def velocity(self, xy: np.ndarray, t: float | np.ndarray = 0.0,
                 depth: float | np.ndarray | None = None) -> np.ndarray:
        xy = _points(xy)
        t = _times(t, xy.shape[:-1])
        z = None if depth is None else _times(depth, xy.shape[:-1])
        out = np.zeros(xy.shape)
        for sub, weight in zip(self.fields, self._weights(t), strict=True):
            used = weight != 0.0
            if used.all():
                out += weight[..., None] * sub.velocity_at(xy, t, z)
            elif used.any():
                out[used] += weight[used, None] * sub.velocity_at(
                    xy[used], t[used], None if z is None else z[used])
        return out

    @property
    def is_steady(self) -> bool:
        return len(self.fields) == 1 and self.fields[0].is_steady

    @property
    def varies_with_depth(self) -> bool:
        return any(sub.varies_with_depth for sub in self.fields)

    def kernel_terms(self) -> KernelTerms | None:
        """One :class:`ScheduleTerm` of the fields' terms; ``None`` if some field has none."""
        parts = [sub.kernel_terms() for sub in self.fields]
        if any(part is None for part in parts):
            return None
        return KernelTerms((ScheduleTerm(self._times, self.interpolation == "linear", tuple(parts)),))

    def to_dict(self) -> dict:
        return {"type": "schedule", "fields": [f.to_dict() for f in self.fields],
                "times": list(self.times), "interpolation": self.interpolation}

    @classmethod
    def from_dict(cls, value: Mapping, base_dir: str | Path | None = None,
                  field: str = "current") -> ScheduledCurrent:
        check_keys(value, field, ("type", "interpolation"), required=("fields", "times"))
        subfields = _fields_from_list(value["fields"], base_dir, field)
        with _within(field):
            return cls(subfields, value["times"], value.get("interpolation", "step"))


@dataclass(frozen=True)
class SumCurrent(CurrentField, type_name="sum"):
    """The sum of several current fields (e.g. a uniform drift plus vortices)."""

    fields: tuple[CurrentField, ...]


    def __post_init__(self) -> None:
        object.__setattr__(self, "fields", _field_tuple(self.fields))

    def velocity(self, xy: np.ndarray, t: float | np.ndarray = 0.0,
                 depth: float | np.ndarray | None = None) -> np.ndarray:
        xy = _points(xy)
        out = np.zeros(xy.shape)
        for sub in self.fields:
            out += sub.velocity_at(xy, t, depth)
        return out

    @property
    def is_steady(self) -> bool:
        return all(sub.is_steady for sub in self.fields)

    @property
    def varies_with_depth(self) -> bool:
        return any(sub.varies_with_depth for sub in self.fields)

    def kernel_terms(self) -> KernelTerms | None:
        """The fields' terms in order; ``None`` if some field has none."""
        return KernelTerms.total([sub.kernel_terms() for sub in self.fields])

    def to_dict(self) -> dict:
        return {"type": "sum", "fields": [f.to_dict() for f in self.fields]}

    @classmethod
    def from_dict(cls, value: Mapping, base_dir: str | Path | None = None,
                  field: str = "current") -> SumCurrent:
        check_keys(value, field, ("type",), required=("fields",))
        return cls(_fields_from_list(value["fields"], base_dir, field))


def _field_tuple(value: Any) -> tuple[CurrentField, ...]:
    return instances(value, CurrentField, "fields")


def _fields_from_list(value: Any, base_dir: str | Path | None, field: str,
                      ) -> tuple[CurrentField, ...]:
    items = _sequence(value, f"{field}.fields")
    return tuple(current_from_dict(item, base_dir, f"{field}.fields[{i}]")
                 for i, item in enumerate(items))


# ------------------------------------------------------------------------ public API

def current_from_dict(
    value: Mapping | None, base_dir: str | Path | None = None, field: str = "current"
) -> CurrentField:
    """Build a current field from its ``FORMATS.md`` form.

    Parameters
    ----------
    value : dict or None
        ``None`` is still water; otherwise ``{"type": "linear" | "lamb" | "grid" |
        "schedule" | "sum", ...}``, or the ``type_name`` of a registered subclass
        of :class:`CurrentField`.
    base_dir : path, optional
        Directory that relative ``"grid"`` paths are resolved against (the problem
        file's directory); the working directory by default.
    field : str
        Field path used in error messages, e.g. ``"current.fields[1]"``.

    Raises
    ------
    ProblemError
        Unknown type or key, or an invalid value; the message names the field path.
    DataError
        A ``"grid"`` file that is missing or unusable.
    """
    if value is None:
        return StillWater()
    mapping(value, field)
    kind = value.get("type")
    if not isinstance(kind, str) or kind not in _REGISTRY:
        raise ProblemError(f"{field}.type: unknown current type {kind!r} "
                           f"(known: {', '.join(sorted(_REGISTRY))})")
    return _REGISTRY[kind].from_dict(value, base_dir, field)


def speed_bounds(
    field: CurrentField,
    xy_low: Sequence[float],
    xy_high: Sequence[float],
    times: Sequence[float] = (0.0,),
    n: int = 64,
) -> tuple[float, float]:
    """Minimum and maximum current speed (m/s) sampled over a box.

    Samples an ``n`` x ``n`` grid spanning ``xy_low``..``xy_high`` (metres, corners
    included) at each of ``times`` (seconds). It is a sample, not a bound: use it to
    warn about or refuse a current faster than the vehicle everywhere.
    """
    low = finite_array(xy_low, "xy_low", shape=(2,))
    high = finite_array(xy_high, "xy_high", shape=(2,))
    if np.any(high < low):
        raise ProblemError("xy_high: must be >= xy_low in both coordinates")
    n = integer(n, "n")
    if n < 2:
        raise ProblemError(f"n: must be >= 2, got {n}")
    times = finite_array(times, "times", shape=(None,))
    grid = np.stack(np.meshgrid(np.linspace(low[0], high[0], n),
                                np.linspace(low[1], high[1], n)), axis=-1)
    points = np.broadcast_to(grid, (times.size, n, n, 2))
    speed = np.linalg.norm(field.velocity(points, times[:, None, None]), axis=-1)
    return float(speed.min()), float(speed.max())
