"""The backend registry: built-ins, entry-point plug-ins, and ``register_backend``.

Backends register under a short unique name; a collision is an error. Every public
module below ``riimpii.solvers`` is a built-in backend family, imported on first use of the
registry (so a module must not import its native solver at import time); third-party packages add backends
through the entry-point group ``riimpii.backends`` (each entry point names a
:class:`~riimpii.backend.Backend` subclass). Availability of optional solvers is
checked with ``importlib.util.find_spec``, without importing them.
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import warnings
from importlib.metadata import entry_points

from riimpii.backend import Backend
from riimpii.errors import BackendError, BackendNotInstalledError

ENTRY_POINT_GROUP = "riimpii.backends"
DEFAULT_BACKENDS = {"route": "greedy", "trajectory": "straight"}
BASELINES = ("riimpii.solvers.route.greedy", "riimpii.solvers.trajectory.straight")
"""Listed first: the baselines every other backend is measured against."""

_registry: dict[str, Backend] = {}
_loaded = False


def register_backend(backend: type[Backend] | Backend) -> type[Backend] | Backend:
    """Register a backend class (or instance) under its ``name``; usable as a decorator."""
    instance = backend() if isinstance(backend, type) else backend
    if not isinstance(instance, Backend):
        raise BackendError(f"backend: expected a riimpii Backend, got {type(instance).__name__}")
    name = getattr(instance, "name", None)
    if not isinstance(name, str) or not name:
        raise BackendError(f"backend: {type(instance).__name__} has no name")
    if name in _registry and type(_registry[name]) is not type(instance):
        raise BackendError(f"backend '{name}': name already registered by {type(_registry[name]).__name__}")
    _registry[name] = instance
    return backend


def _load() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    from riimpii import solvers

    for module in pkgutil.walk_packages(solvers.__path__, prefix="riimpii.solvers."):
        if not module.name.rpartition(".")[2].startswith("_"):
            importlib.import_module(module.name)
    for entry in entry_points(group=ENTRY_POINT_GROUP):
        try:
            register_backend(entry.load())
        except Exception as error:  # a broken plug-in must not break riimpii
            warnings.warn(f"riimpii: backend plug-in '{entry.name}' not loaded: {error}",
                          RuntimeWarning, stacklevel=2)


def _listing_order(item: tuple[int, tuple[str, Backend]]) -> tuple[int, str, int]:
    index, (_, backend) = item
    module = type(backend).__module__
    if module in BASELINES:
        return 0, module, index
    if module.startswith("riimpii.solvers."):
        return 1, module, index
    return 2, "", index


def backends() -> dict[str, Backend]:
    """Every registered backend by name: the baselines, the built-ins by module, then the
    rest in registration order (the same listing whatever was imported first)."""
    _load()
    ordered = sorted(enumerate(_registry.items()), key=_listing_order)
    return {name: backend for _, (name, backend) in ordered}


def is_installed(backend: Backend) -> bool:
    """True when every module the backend ``requires`` can be found (not imported)."""
    return all(importlib.util.find_spec(module.split(".")[0]) is not None
               for module in backend.capabilities.requires)


def backends_for(kind: str, installed_only: bool = True) -> list[str]:
    """Names of the backends that solve problems of ``kind``."""
    return [
        name
        for name, backend in backends().items()
        if kind in backend.capabilities.problem_kinds and (not installed_only or is_installed(backend))
    ]


def get_backend(backend: str | Backend | None, kind: str) -> Backend:
    """Resolve a name or instance to a backend able to solve a ``kind`` problem."""
    if backend is None:
        backend = DEFAULT_BACKENDS[kind]
    if isinstance(backend, Backend):
        instance = backend
    elif isinstance(backend, str):
        known = backends()
        if backend not in known:
            raise BackendError(
                f"backend: unknown backend '{backend}' (known: {', '.join(known)})"
            )
        instance = known[backend]
    else:
        raise BackendError(f"backend: expected a name or a Backend, got {type(backend).__name__}")
    if kind not in instance.capabilities.problem_kinds:
        able = ", ".join(backends_for(kind, installed_only=False)) or "none"
        raise BackendError(
            f"backend '{instance.name}': cannot solve {kind} problems (backends that can: {able})"
        )
    if not is_installed(instance):
        missing = [m for m in instance.capabilities.requires
                   if importlib.util.find_spec(m.split(".")[0]) is None]
        extra = instance.capabilities.extra
        hint = f"pip install 'riimpii[{extra}]'" if extra else f"install {', '.join(missing)}"
        raise BackendNotInstalledError(
            f"backend '{instance.name}': needs {', '.join(missing)}, which is not installed ({hint})"
        )
    return instance
