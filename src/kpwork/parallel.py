"""One way to run the workbook's embarrassingly parallel work: here, or on a Dask cluster.

:func:`imap_ordered` (and :func:`map_ordered`, its list) applies ``fn`` to every item and
gives the results in input order, on one of three back ends:

* ``workers <= 1`` and no scheduler: in this process, no pool;
* ``workers > 1``: a local pool of spawned processes (``concurrent.futures``);
* a Dask scheduler named by ``scheduler=`` or ``$KPWORK_DASK_SCHEDULER``
  (``tcp://host:8786``): tasks go to ``dask.distributed`` workers; ``workers`` is then
  ignored (the cluster has its own).

Per-worker state (a pybullet renderer, a loaded model) is built by ``init(*initargs)`` once per
worker process, and per thread on a Dask worker with several threads, and handed to
``fn(state, item)``; without ``init`` the call is ``fn(item)``. Results never depend on the back
end or on which worker ran an item, as long as ``fn`` draws its randomness from the item (seeds
per item), not from the worker: ``tests/test_parallel.py`` checks byte-identical outputs of
notebook 02's renders and notebook 06's Monte Carlo between the back ends.

An exception in ``fn`` is raised by the caller as :class:`TaskError`, naming ``fn``, the item's
index and the item. On Dask every task first checks that its worker runs the same kpwork files
and library versions as the client (:func:`environment_digest`); a worker on another checkout
fails the run instead of writing different bytes.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import hashlib
import importlib.metadata
import multiprocessing as mp
import os
import platform
import re
import reprlib
import signal
import socket
import sys
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

SCHEDULER_ENV = "KPWORK_DASK_SCHEDULER"
CONNECT_TIMEOUT_S = 20.0  # how long to wait for a scheduler before giving up

# the libraries whose versions can change a stage's bytes (PNG encoder, solvers, renderer, nets)
_DIGEST_DISTS = (
    "numpy",
    "scipy",
    "opencv-python-headless",
    "torch",
    "pybullet",
    "pycolmap",
    "pandas",
    "scikit-image",
)


class TaskError(RuntimeError):
    """``fn`` raised on one item; the message names ``fn``, the item's index and the item."""

    def __init__(self, message: str, index: int | None = None, item: str | None = None) -> None:
        super().__init__(message)
        self.index, self.item = index, item

    def __reduce__(self):  # crosses process boundaries with its fields
        return (TaskError, (str(self), self.index, self.item))


def scheduler_address(scheduler: str | None = None) -> str | None:
    """The Dask scheduler to use: ``scheduler``, else ``$KPWORK_DASK_SCHEDULER``, else None
    (local). An empty string means local whatever the environment says."""
    addr = os.environ.get(SCHEDULER_ENV, "") if scheduler is None else scheduler
    return addr.strip() or None


def describe(workers: int = 1, scheduler: str | None = None) -> str:
    """Where :func:`imap_ordered` with these arguments runs, in words."""
    addr = scheduler_address(scheduler)
    if addr:
        return f"dask cluster at {addr}"
    return "in process" if workers <= 1 else f"local pool of {workers} processes"


def map_ordered(
    fn: Callable,
    items: Iterable,
    *,
    workers: int = 1,
    init: Callable | None = None,
    initargs: tuple = (),
    teardown: Callable | None = None,
    chunksize: int = 1,
    scheduler: str | None = None,
) -> list:
    """``[fn(item) for item in items]`` (``fn(state, item)`` with ``init``) on the back end
    the arguments name; see :func:`imap_ordered`."""
    return list(
        imap_ordered(
            fn,
            items,
            workers=workers,
            init=init,
            initargs=initargs,
            teardown=teardown,
            chunksize=chunksize,
            scheduler=scheduler,
        )
    )


def imap_ordered(
    fn: Callable,
    items: Iterable,
    *,
    workers: int = 1,
    init: Callable | None = None,
    initargs: tuple = (),
    teardown: Callable | None = None,
    chunksize: int = 1,
    scheduler: str | None = None,
) -> Iterator:
    """Yield ``fn(item)`` (``fn(state, item)`` with ``init``) for every item, in input order.

    Parameters
    ----------
    fn, init, teardown : module-level callables (they are pickled by reference to reach the
        workers). ``state = init(*initargs)`` is built once per worker process (per thread on a
        multi-threaded Dask worker); ``teardown(state)`` releases it when the map ends, in this
        process and on Dask workers (a local pool's processes just exit).
    workers : local processes; ``<= 1`` runs in this process. Ignored on Dask.
    chunksize : items per task: one task pickles ``fn``, ``init`` and ``initargs`` once.
    scheduler : Dask scheduler address; None reads ``$KPWORK_DASK_SCHEDULER``; ``""`` forces
        the local back ends.

    Raises
    ------
    TaskError
        ``fn`` raised on an item (the first in input order that the caller reaches).
    """
    if chunksize < 1:
        raise ValueError(f"chunksize must be >= 1, got {chunksize}")
    if teardown is not None and init is None:
        raise ValueError("teardown needs an init: it releases the state init builds")
    items = list(items)
    addr = scheduler_address(scheduler)
    task = _Task(
        fn,
        init,
        tuple(initargs),
        teardown,
        uuid.uuid4().hex,
        environment_digest() if addr else None,
    )
    if addr:
        return _dask(task, items, chunksize, addr)
    if workers <= 1:
        return _in_process(task, items)
    return _pool(task, items, chunksize, workers)


# ---------------------------------------------------------------------- the task
@dataclass(frozen=True)
class _Task:
    fn: Callable
    init: Callable | None
    initargs: tuple
    teardown: Callable | None
    key: str  # one map call: its state is built once per worker and dropped at its end
    digest: str | None = field(default=None)  # the client's environment; checked on Dask

    @property
    def name(self) -> str:
        fn = self.fn.func if isinstance(self.fn, functools.partial) else self.fn
        return f"{getattr(fn, '__module__', '')}.{getattr(fn, '__qualname__', repr(fn))}"

    def call(self, state, index: int, item):
        try:
            return self.fn(state, item) if self.init is not None else self.fn(item)
        except Exception as e:
            what = reprlib.repr(item)
            # the innermost frame: a cause's traceback does not survive the trip from a worker
            f = traceback.extract_tb(e.__traceback__)[-1]
            raise TaskError(
                f"{self.name} failed on item {index} ({what}): "
                f"{type(e).__name__}: {e} [{f.filename}:{f.lineno} in {f.name}]",
                index,
                what,
            ) from e


# Per-worker state, keyed by (map call, thread). Built inside the task rather than by a pool
# initializer or a Dask WorkerPlugin so that one mechanism serves both back ends, workers that
# join a cluster mid-map get their state too, and threads of one Dask worker never share a
# pybullet client.
_STATE: dict[tuple[str, int], Any] = {}
_STATE_LOCK = threading.Lock()


def _state(task: _Task):
    k = (task.key, threading.get_ident())
    with _STATE_LOCK:
        if k in _STATE:
            return _STATE[k]
    stale = _pop_state(lambda key: key[1] == k[1])  # one map's state per thread at a time
    _teardown_all(task.teardown, stale)
    st = task.init(*task.initargs)
    with _STATE_LOCK:
        _STATE[k] = st
    return st


def _pop_state(which: Callable[[tuple[str, int]], bool]) -> list:
    with _STATE_LOCK:
        keys = [k for k in _STATE if which(k)]
        return [_STATE.pop(k) for k in keys]


def _teardown_all(teardown: Callable | None, states: list) -> None:
    if teardown is not None:
        for st in states:
            teardown(st)


def _drop_state(key: str, teardown: Callable | None) -> int:
    """Release one map call's state in this process (run on each Dask worker at its end)."""
    states = _pop_state(lambda k: k[0] == key)
    _teardown_all(teardown, states)
    return len(states)


def _run_chunk(task: _Task, start: int, chunk: list) -> list:
    if task.digest is not None and task.digest != environment_digest():
        raise RuntimeError(
            f"worker on {socket.gethostname()} (pid {os.getpid()}) runs kpwork "
            f"{environment_digest()[:12]}, the client {task.digest[:12]}: install the same "
            f"commit and library versions ({', '.join(_DIGEST_DISTS)}) on every node"
        )
    state = _state(task) if task.init is not None else None
    return [task.call(state, start + k, item) for k, item in enumerate(chunk)]


_DIGEST: str | None = None


def environment_digest() -> str:
    """sha256 over this kpwork's package files, the Python version and the versions of the
    libraries that can change a stage's bytes; equal on every node of a consistent cluster."""
    global _DIGEST
    if _DIGEST is None:
        h = hashlib.sha256()
        root = Path(__file__).resolve().parent
        for p in sorted(root.rglob("*")):
            if p.is_file() and "__pycache__" not in p.parts:
                h.update(str(p.relative_to(root)).encode() + b"\0" + p.read_bytes() + b"\0")
        h.update(platform.python_version().encode())
        for d in _DIGEST_DISTS:
            try:
                v = importlib.metadata.version(d)
            except importlib.metadata.PackageNotFoundError:
                v = "-"
            h.update(f"\0{d}={v}".encode())
        _DIGEST = h.hexdigest()
    return _DIGEST


# ---------------------------------------------------------------------- back ends
def _chunks(items: list, chunksize: int) -> list[tuple[int, list]]:
    return [(k, items[k : k + chunksize]) for k in range(0, len(items), chunksize)]


def _in_process(task: _Task, items: list) -> Iterator:
    state = task.init(*task.initargs) if task.init is not None else None
    try:
        for i, item in enumerate(items):
            yield task.call(state, i, item)
    finally:
        if task.teardown is not None:
            task.teardown(state)


PARENT_POLL_S = 0.5  # how often a pool worker looks whether its parent still lives


def _exit_with_parent(parent_pid: int, from_main_thread: bool) -> None:
    """Pool worker initializer: the worker ends when the process that started it does (a
    killed kernel must not leave workers rendering, then idling at hundreds of MB each).

    On Linux, ``prctl(PR_SET_PDEATHSIG, SIGTERM)`` (through ctypes: the standard library has
    no binding and the one package that has, python-prctl, is not a dependency); it fires
    when the *thread* that spawned the worker ends, so it is set only for pools started from
    the main thread. Everywhere, a daemon thread also polls the parent's pid (process
    semantics, any platform) and ends the worker once it was re-parented.
    """
    if from_main_thread and sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass  # the watch thread below still ends the worker

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(PARENT_POLL_S)

    if os.getppid() != parent_pid:  # the parent died while this worker started
        os._exit(1)
    threading.Thread(target=watch, name="kpwork-parent-watch", daemon=True).start()


def _pool(task: _Task, items: list, chunksize: int, workers: int) -> Iterator:
    chunks = _chunks(items, chunksize)
    if not chunks:
        return
    # spawn, not fork: a forked child would inherit the parent's pybullet client and torch
    # threads
    ex = cf.ProcessPoolExecutor(
        min(workers, len(chunks)),
        mp_context=mp.get_context("spawn"),
        initializer=_exit_with_parent,
        initargs=(os.getpid(), threading.current_thread() is threading.main_thread()),
    )
    try:
        for out in ex.map(_run_chunk, [task] * len(chunks), *zip(*chunks, strict=True)):
            yield from out
    finally:  # on an error (or an abandoned iterator) skip the chunks not started
        ex.shutdown(wait=True, cancel_futures=True)


_CLIENTS: dict[str, Any] = {}


def client(address: str):
    """The ``dask.distributed.Client`` of ``address``, one per process (connecting costs a
    round trip and a handshake)."""
    if address not in _CLIENTS or _CLIENTS[address].status in ("closed", "closing"):
        try:
            from distributed import Client
        except ImportError as e:  # pragma: no cover - a dependency of the package
            raise RuntimeError(
                f"a Dask scheduler is named ({address}) but dask.distributed "
                "is not installed: pip install 'dask[distributed]'"
            ) from e
        try:
            _CLIENTS[address] = Client(address, set_as_default=False, timeout=CONNECT_TIMEOUT_S)
        except OSError as e:
            raise RuntimeError(
                f"cannot reach the Dask scheduler {address} (from "
                f"scheduler= or ${SCHEDULER_ENV}): {e}"
            ) from e
    return _CLIENTS[address]


def close_client(address: str) -> None:
    """Close this process's client of ``address`` (before its cluster goes away, so that the
    client does not keep trying to reconnect)."""
    c = _CLIENTS.pop(address, None)
    if c is not None:
        c.close()


def _dask(task: _Task, items: list, chunksize: int, address: str) -> Iterator:
    chunks = _chunks(items, chunksize)
    if not chunks:
        return
    c = client(address)
    name = re.sub(r"[^A-Za-z0-9_.]+", "-", task.name)[-60:]
    futures = [
        c.submit(_run_chunk, task, s, ch, key=f"kpwork-{name}-{task.key}-{s}", pure=False)
        for s, ch in chunks
    ]
    try:
        for f in futures:
            yield from f.result()
    finally:
        c.cancel(futures)
        if task.init is not None:
            try:
                c.run(_drop_state, task.key, task.teardown)
            except Exception:  # noqa: BLE001 - a worker gone since holds no state to release
                pass
