"""Shared fixtures and the hypothesis profile (derandomised, so CI is repeatable)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60)
settings.load_profile("ci")

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


@pytest.fixture
def shared_benchmarks() -> Path:
    path = SHARED / "benchmarks" / "op"
    if not path.is_dir():
        pytest.skip(f"benchmark data not found at {path}")
    return path
