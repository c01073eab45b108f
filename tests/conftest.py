"""Shared fixtures and the hypothesis profile (derandomised, so CI is repeatable)."""

from __future__ import annotations

import os
import threading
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


@pytest.fixture
def fifo(tmp_path):
    """Make FIFOs that cannot hang a test: a watchdog opens each for writing after 10 s.

    A reader that blocked on one is then released and sees an empty file, which fails
    the test's assertion instead of hanging the run.
    """
    timers = []

    def make(path: Path) -> Path:
        os.mkfifo(path)

        def release() -> None:
            try:
                os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:  # nobody is reading: nothing to release
                pass

        timer = threading.Timer(10.0, release)
        timer.start()
        timers.append(timer)
        return path

    yield make
    for timer in timers:
        timer.cancel()
