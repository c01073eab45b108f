"""Resumable runs: an append-only JSON-lines store with its manifest, and the loop that fills it.

``riimpii montecarlo`` and ``riimpii bench`` keep their results in a folder that a run
started again continues, running only the tasks it does not hold yet:

- ``runs.jsonl``: one JSON object per finished task, each with a unique string ``key``.
  The driver alone writes it, a line whole with one ``write`` flushed to disk, so the
  store is readable at every moment. A last line cut short (no newline) by a killed
  driver is ignored when read and trimmed when the run resumes. Any other line that is
  not a JSON object with a string ``key`` is skipped with a warning naming the file and
  the line, and its task runs again: the new row is appended, the file is never
  rewritten, so no other row is lost.
- ``manifest.json``: ``kind``, the command whose runs the folder holds (``montecarlo``
  or ``bench``), and the settings its rows depend on. A folder of the other kind or of
  other settings is refused rather than mixed, and so is a folder with rows and no
  manifest: nothing then says which settings its rows were run with.
- ``runs.lock``: locked (``flock``, exclusive) by the one process writing the folder; a
  second writer is refused at once. The kernel drops the lock when its holder's file
  is closed or its process dies, so a killed run never blocks the next one.

:func:`run_pending` runs every task whose key the store lacks, in this process, on a
pool of fresh processes, or on any ``concurrent.futures.Executor`` (a Dask client's
``get_executor()`` included), and appends each row as it comes back.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import fcntl
import json
import multiprocessing
import os
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

from riimpii.errors import DataError, OptionError
from riimpii.io import MAX_DATA_BYTES, read_bytes, read_json, write_json

STORE = "runs.jsonl"
MANIFEST = "manifest.json"
LOCK = "runs.lock"
UNTAGGED = "montecarlo"
"""The kind of a manifest that names none: a sweep's manifest may hold its settings alone."""

Task = TypeVar("Task")


class Store:
    """The append-only JSON-lines store in ``folder``.

    Reading it needs no lock; writing it (:meth:`append`, :meth:`repair`,
    :meth:`claim`) is for the holder of its lock (:meth:`lock`, :func:`open_store`).
    """

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.path = self.folder / STORE
        self.manifest_path = self.folder / MANIFEST
        self._lock: int | None = None

    def rows(self) -> list[dict[str, Any]]:
        """Every stored row, in file order.

        Blank lines and a last line cut short (no newline) are passed over silently;
        any other line that is not a JSON object with a string ``key`` is skipped with a
        ``RuntimeWarning`` naming the file and the line number.
        """
        data = self._read()
        rows = []
        for number, line in enumerate(data.split(b"\n")[:-1], start=1):
            if not line.strip():
                continue
            row, reason = _parse(line)
            if row is None:
                warnings.warn(f"riimpii: {self.path}:{number}: skipped, {reason}; "
                              "a resumed run runs its task again", RuntimeWarning, stacklevel=2)
            else:
                rows.append(row)
        return rows

    def repair(self) -> None:
        """Trim a last line left half written by a killed driver."""
        data = self._read()
        end = data.rfind(b"\n") + 1
        if end != len(data):
            with open(self.path, "r+b") as stream:
                stream.truncate(end)

    def _read(self) -> bytes:
        """The store's bytes, empty when there is no store yet.

        Read as every input file is (:func:`riimpii.io.read_bytes`): a FIFO, a device, a
        folder or a store over ``MAX_DATA_BYTES`` (1 GiB) is a one-line DataError naming
        it, not a wait for a writer or an endless read.
        """
        if not self.path.exists():
            return b""
        return read_bytes(self.path, MAX_DATA_BYTES)

    def append(self, row: Mapping[str, Any]) -> None:
        """Add ``row`` as one line, written with one ``write`` and flushed to disk."""
        line = (json.dumps(row, allow_nan=False) + "\n").encode("utf-8")
        handle = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            os.write(handle, line)
            os.fsync(handle)
        finally:
            os.close(handle)

    def lock(self) -> None:
        """Become the folder's one writer; a DataError if another holds the lock.

        ``flock`` locks an open file description, so two ``Store`` objects of one
        process exclude each other as two processes do.
        """
        handle = os.open(self.folder / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(handle)
            raise DataError(f"{self.folder}: another riimpii run is writing to this folder; "
                            "wait for it to end or use another --out") from None
        self._lock = handle

    def unlock(self) -> None:
        """Let another writer in (closing the locked file releases the lock)."""
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def claim(self, kind: str, settings: Mapping[str, Any], grows: Sequence[str] = (),
              noun: str | None = None) -> dict[str, Any]:
        """Check the folder holds runs of ``kind`` and ``settings``; write the manifest.

        The settings named in ``grows`` may differ (the larger is recorded); every
        other one must equal the recorded value. ``noun`` names the kind in messages.
        Returns the settings recorded.
        """
        wanted = dict(settings)
        if not self.manifest_path.exists():
            if self._read().strip():
                raise DataError(f"{self.path}: holds runs but {MANIFEST} is missing, so the settings "
                                f"they were run with are unknown; use another --out or delete {STORE}")
        else:
            recorded = read_json(self.manifest_path)
            if not isinstance(recorded, dict):
                raise DataError(f"{self.manifest_path}: expected a JSON object, "
                                f"got {type(recorded).__name__}")
            owner = recorded.pop("kind", UNTAGGED)
            if owner != kind:
                raise DataError(f"{self.folder}: this folder holds the runs of 'riimpii {owner}', "
                                f"not of 'riimpii {kind}'; use another --out")
            if _without(recorded, grows) != _without(wanted, grows):
                raise DataError(f"{self.manifest_path}: this folder holds a {noun or kind} with other "
                                f"arguments ({recorded}); use another --out or the same arguments")
            for name in grows:
                wanted[name] = max(recorded.get(name, wanted[name]), wanted[name])
        write_json(self.manifest_path, {"kind": kind, **wanted})
        return wanted


def _parse(line: bytes) -> tuple[dict[str, Any] | None, str]:
    """The row a line holds, or ``None`` and why it is not one."""
    try:
        row = json.loads(line)
    except (ValueError, RecursionError) as error:  # JSONDecodeError and UnicodeDecodeError included
        return None, f"not JSON ({error})"
    if not isinstance(row, dict) or not isinstance(row.get("key"), str):
        return None, "not a JSON object with a string 'key'"
    return row, ""


def _without(settings: Mapping[str, Any], names: Sequence[str]) -> dict[str, Any]:
    return {key: value for key, value in settings.items() if key not in names}


@contextlib.contextmanager
def open_store(folder: str | Path, kind: str, settings: Mapping[str, Any] | None = None,
               grows: Sequence[str] = (), noun: str | None = None) -> Iterator[Store]:
    """The store of ``folder``, locked for writing, manifest checked (:meth:`Store.claim`), cut line trimmed.

    The folder is created if missing; the lock is released when the block ends.
    """
    store = Store(folder)
    store.folder.mkdir(parents=True, exist_ok=True)
    store.lock()
    try:
        store.claim(kind, settings or {}, grows, noun)
        store.repair()
        yield store
    finally:
        store.unlock()


@dataclasses.dataclass(frozen=True)
class Resumed:
    """What :func:`run_pending` leaves: every stored row by key, and how many tasks it ran."""

    rows: dict[str, dict[str, Any]]
    ran: int


def run_pending(
    store: Store,
    tasks: Sequence[Task],
    run: Callable[[Task], dict[str, Any]],
    key: Callable[[Task], str],
    error_row: Callable[[Task, str], dict[str, Any]] | None = None,
    executor: concurrent.futures.Executor | None = None,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> Resumed:
    """Run every task whose ``key`` is not in ``store``, appending each row as it comes.

    ``run(task)`` returns the task's row, whose ``"key"`` is ``key(task)``. With
    ``workers=0`` the tasks run one after another in this process. Otherwise
    ``executor`` may be any ``concurrent.futures.Executor``, fed every task at once; by
    default a pool of ``workers`` fresh processes (:func:`process_pool`), fed at most
    ``workers`` tasks at a time so that when a worker dies the tasks it may have held
    are known: they are retried once in a fresh pool, and a task whose worker dies
    twice is stored as ``error_row(task, "crashed: ...")``. An exception out of ``run``
    (or out of the executor, e.g. a task that cannot be pickled) is stored as
    ``error_row(task, "Type: message")``, or propagates where ``error_row`` is None.

    ``progress(done, total)`` counts the tasks of ``tasks`` stored; it is called before
    the first task runs and after each one.
    """
    if workers < 0:
        raise OptionError(f"workers: must be >= 0, got {workers}")
    rows = {row["key"]: row for row in store.rows()}
    queue = [task for task in tasks if key(task) not in rows]
    ran, total = len(queue), len(tasks)
    done = total - ran
    if progress:
        progress(done, total)

    def finish(task: Task, row: dict[str, Any]) -> None:
        nonlocal done
        store.append(row)
        rows[key(task)] = row
        done += 1
        if progress:
            progress(done, total)

    def failed(task: Task, error: Exception) -> None:
        if error_row is None:
            raise error
        finish(task, error_row(task, f"{type(error).__name__}: {error}"))

    if executor is None and workers == 0:
        for task in queue:
            try:
                row = run(task)
            except Exception as error:
                failed(task, error)
            else:
                finish(task, row)
        return Resumed(rows, ran)

    deaths: dict[str, int] = {}
    window = len(queue) if executor is not None else workers
    while queue:
        pool = executor or process_pool(workers)
        running: dict[concurrent.futures.Future, Task] = {}
        try:
            while queue or running:
                while queue and len(running) < window:
                    task = queue.pop(0)
                    running[pool.submit(run, task)] = task
                finished, _ = concurrent.futures.wait(running, return_when=concurrent.futures.FIRST_COMPLETED)
                for future in finished:
                    task = running.pop(future)
                    try:
                        row = future.result()
                    except concurrent.futures.process.BrokenProcessPool:
                        running[future] = task
                        raise
                    except Exception as error:
                        failed(task, error)
                    else:
                        finish(task, row)
        except concurrent.futures.process.BrokenProcessPool:
            for task in running.values():
                deaths[key(task)] = deaths.get(key(task), 0) + 1
                if deaths[key(task)] < 2:
                    queue.insert(0, task)
                elif error_row is None:
                    raise
                else:
                    finish(task, error_row(task, "crashed: the worker process died twice on this task"))
        finally:
            if executor is None:
                pool.shutdown(wait=False, cancel_futures=True)
    return Resumed(rows, ran)


THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "RIIMPII_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                    "MKL_NUM_THREADS")
"""Thread-pool sizes pinned to 1 in each worker: one task per core, no oversubscription."""


def one_thread_per_worker() -> None:
    """Worker initializer: numba, OpenMP and BLAS run one thread each in this process.

    The variables hold for libraries loaded from now on (numba reads its own at import,
    which comes later: the solvers are imported on first use). numpy, which every task
    uses, is loaded once they are set, and threadpoolctl limits whatever BLAS is loaded.
    """
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"
    import numpy  # noqa: F401
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def process_pool(workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """A pool of ``workers`` fresh (spawned) processes, one thread each."""
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
        initializer=one_thread_per_worker)
