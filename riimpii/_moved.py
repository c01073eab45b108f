"""Old module paths kept for one release: each warns once and forwards to the new home."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any


def forward(old: str, new: str) -> Callable[[str], Any]:
    """Warn that ``old`` moved to ``new``; return a module ``__getattr__`` reading from ``new``."""
    warnings.warn(f"{old} is deprecated and will be removed in riimpii 0.3; import {new} instead",
                  DeprecationWarning, stacklevel=3)
    target = importlib.import_module(new)

    def __getattr__(name: str) -> Any:
        return getattr(target, name)

    return __getattr__
