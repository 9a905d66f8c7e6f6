"""Where a command's units of work run: this machine's processes, or a Ray cluster.

Every parallel command splits its work into independent units (trials of a collection, episodes of
a benchmark, input configurations of a training run) and writes each finished unit itself, in the
parent process. The backend only decides where a unit is computed:

- ``local`` (default): a pool of processes on this machine (:func:`ipe_gym.runs.worker_pool`), or the
  parent itself when one worker is asked for;
- ``ray``: Ray actors on a cluster, one per worker, each running the unit functions of the installed
  ipe-gym (``pip install "ipe-gym[ray]"`` on every node).

Units are seeded by what they are, not by where they run, so both backends write byte-identical
files; an interrupted run resumes from the units already on disk, whichever backend wrote them.

The backend is chosen for a block of code, as joblib's ``parallel_backend`` is::

    with use_backend("ray", address="auto"):
        collect("IPECeiling-v0", "data.parquet", trials=20)
"""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import contextvars
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

from ipe_gym.runs import worker_pool

BACKENDS = ("local", "ray")
BackendKind = Literal["local", "ray"]
RAY_EXTRA = 'pip install "ipe-gym[ray]"'
SIGNAL_POLL_SECONDS = 0.2  # how long an interruption may wait for the main thread to notice it

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class Backend:
    """The backend in force: its kind and, for Ray, the cluster address it connected to.

    ``actors`` are the Ray workers of the block: started by its first parallel step and kept for the
    next, so a command of several steps (a baseline, a collection, a training run) pays each
    worker's start-up (importing the package, loading its compiled kernels) once."""

    kind: BackendKind = "local"
    address: str | None = None
    actors: list[Any] = field(default_factory=list, compare=False, repr=False)


_current: contextvars.ContextVar[Backend | None] = contextvars.ContextVar("ipe_gym_backend", default=None)
_LOCAL = Backend()


def current_backend() -> Backend:
    """The backend of the innermost :func:`use_backend` block (``local`` outside any)."""
    return _current.get() or _LOCAL


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ValueError(f"the ray backend needs Ray: {RAY_EXTRA}") from None
    return ray


@contextlib.contextmanager
def use_backend(kind: str = "local", address: str | None = None) -> Iterator[Backend]:
    """Run the parallel units of the block on ``kind``'s workers.

    ``address`` is a Ray cluster's address (``HOST:6379``, or ``auto`` for the cluster this machine
    belongs to); without one a Ray instance is started on this machine for the block. A Ray
    connection this block did not make (the caller's own ``ray.init``) is used and left open."""
    if kind not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {kind!r}")
    if kind == "local":
        if address:
            raise ValueError("--address names a Ray cluster: it needs --backend ray")
        token = _current.set(_LOCAL)
        try:
            yield _LOCAL
        finally:
            _current.reset(token)
        return
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address or None, include_dashboard=False, log_to_driver=False, configure_logging=False)
        except ConnectionError as exc:  # no cluster at that address
            raise ValueError(f"cannot reach a Ray cluster at {address!r} ({exc})") from None
    backend = Backend("ray", address)
    token = _current.set(backend)
    try:
        yield backend
    finally:
        _current.reset(token)
        _kill(ray, backend.actors)
        if started:
            ray.shutdown()


def default_workers() -> int:
    """Workers when the user names none: this machine's cores, or the Ray cluster's CPUs."""
    if current_backend().kind == "ray":
        return max(1, int(_import_ray().cluster_resources().get("CPU", 1)))
    return os.cpu_count() or 1


def run_units(
    function: Callable[[T], R],
    jobs: Sequence[T],
    workers: int,
    on_result: Callable[[int, R], None],
    initializer: Callable[[], None] | None = None,
) -> None:
    """``on_result(index, function(jobs[index]))`` for every job, in the order they finish.

    ``on_result`` runs here, in this process (it writes the finished unit), inside the pool's
    block: an exception it raises, or an interruption while it runs, ends the workers at once, as
    one raised while waiting does. ``function`` and ``initializer`` must be module-level functions
    (they are pickled to the workers). ``initializer`` runs once in each worker before its first
    job. With the local backend and one worker (or one job) everything runs here, in this process,
    and nothing is pickled."""
    if not jobs:
        return
    if current_backend().kind == "local" and (workers <= 1 or len(jobs) == 1):
        if initializer is not None:
            initializer()
        for index, job in enumerate(jobs):
            on_result(index, function(job))
        return
    pool_of = _ray_pool if current_backend().kind == "ray" else worker_pool
    with pool_of(min(workers, len(jobs)), initializer) as pool:
        futures = {pool.submit(function, job): index for index, job in enumerate(jobs)}
        pending = set(futures)
        while pending:
            # a bounded wait: a signal the kernel handed to one of the pool's threads reaches this
            # (main) thread's handler only when its wait returns, so an unbounded one would hear a
            # Ctrl-C only when the next unit finished
            done, pending = concurrent.futures.wait(
                pending, timeout=SIGNAL_POLL_SECONDS, return_when=concurrent.futures.FIRST_COMPLETED
            )
            for future in sorted(done, key=futures.__getitem__):
                on_result(futures[future], future.result())


def shared(value: T) -> T:
    """``value`` as an argument that many units read: under Ray it is stored once in the cluster's
    object store (a reference, which Ray resolves in each worker), locally it is the value itself."""
    if current_backend().kind == "ray":
        return _import_ray().put(value)
    return value


def resolved(value: T) -> T:
    """The value behind :func:`shared`'s reference (in a Ray worker); any other value as it is."""
    if type(value).__name__ == "ObjectRef" and type(value).__module__.startswith("ray"):
        return _import_ray().get(value)
    return value


# ---- Ray ---------------------------------------------------------------------------------------


class _UnitWorker:
    """A Ray actor: one long-lived process that runs units, as a pool worker does. A pool's
    initializer runs once in it, before the first unit of a pool with that initializer."""

    def __init__(self) -> None:
        self._initialized: set[str] = set()

    def run(self, initializer: Callable[[], None] | None, function: Callable[..., Any], *args: Any) -> Any:
        if initializer is not None:
            name = f"{initializer.__module__}.{initializer.__qualname__}"
            if name not in self._initialized:
                initializer()
                self._initialized.add(name)
        return function(*args)


def _kill(ray: Any, actors: list[Any]) -> None:
    for actor in actors:  # a unit still running ends with its actor
        with contextlib.suppress(Exception):
            ray.kill(actor)
    actors.clear()


class RayPool(concurrent.futures.Executor):
    """``workers`` Ray actors behind the ``concurrent.futures`` interface the local pool has.

    A job waits until an actor is free, so at most ``workers`` units run at once, as locally. The
    original exception of a failed unit (not Ray's wrapper) is raised by its future, so a user's
    mistake found in a worker stays a one-line error. The actors are the backend block's: the pool
    starts those it lacks, and :meth:`shutdown` with ``cancel_futures`` (an interruption, a failed
    unit) kills them all, ending the units in flight."""

    def __init__(self, workers: int, initializer: Callable[[], None] | None = None) -> None:
        ray = _import_ray()
        self._ray, self._initializer = ray, initializer
        self._backend = current_backend()
        actor_class = ray.remote(num_cpus=1)(_UnitWorker)
        while len(self._backend.actors) < workers:
            self._backend.actors.append(actor_class.remote())
        self._idle = collections.deque(self._backend.actors[:workers])
        self._waiting: collections.deque[tuple[concurrent.futures.Future, Callable[..., Any], tuple]] = (
            collections.deque()
        )
        self._running: set[concurrent.futures.Future] = set()
        self._lock = threading.Lock()
        self._closed = False

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> concurrent.futures.Future:
        if kwargs:
            raise TypeError("RayPool.submit takes positional arguments only")
        future: concurrent.futures.Future = concurrent.futures.Future()
        with self._lock:
            if self._closed:
                raise RuntimeError("the Ray pool is shut down")
            self._waiting.append((future, fn, args))
            if self._idle:
                self._next(self._idle.popleft())
        return future

    def _next(self, actor: Any) -> None:
        """Give ``actor`` the next waiting job, or mark it idle (the lock is held)."""
        while self._waiting and not self._closed:
            future, fn, args = self._waiting.popleft()
            if future.set_running_or_notify_cancel():
                self._running.add(future)
                reference = actor.run.remote(self._initializer, fn, *args)
                reference.future().add_done_callback(lambda done, future=future: self._finish(actor, future, done))
                return
        self._idle.append(actor)

    def _finish(self, actor: Any, future: concurrent.futures.Future, done: concurrent.futures.Future) -> None:
        with self._lock:
            self._running.discard(future)
        try:
            future.set_result(done.result())
        except concurrent.futures.CancelledError:
            future.cancel()
        except BaseException as exception:  # noqa: BLE001 (handed to the caller's future)
            cause = getattr(exception, "as_instanceof_cause", None)
            future.set_exception(cause() if callable(cause) else exception)
        with self._lock:
            self._next(actor)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        with self._lock:
            self._closed = True
            if cancel_futures:
                while self._waiting:
                    self._waiting.popleft()[0].cancel()
                running = bool(self._running)
        if cancel_futures and running:
            _kill(self._ray, self._backend.actors)


@contextlib.contextmanager
def _ray_pool(workers: int, initializer: Callable[[], None] | None = None) -> Iterator[RayPool]:
    pool = RayPool(workers, initializer)
    try:
        yield pool
    except BaseException:
        pool.shutdown(cancel_futures=True)
        raise
    pool.shutdown()
