"""What every long command shares: output locks, run identity, interruption and worker pools.

- :func:`output_lock` keeps two runs from writing one output at once. The lock is an OS file lock
  (``flock``; ``msvcrt.locking`` on Windows) on a hidden file beside the output, so the kernel
  releases it when its holder dies: a lock file left by a killed run is never stale.
- :func:`setting_differences` names the settings in which a stored run differs from a new one.
- :func:`termination_as_exception` turns SIGTERM into :class:`Terminated`, as Python turns SIGINT
  into ``KeyboardInterrupt``, so ``finally`` blocks run and finished work stays on disk.
- :func:`worker_pool` is a process pool whose workers end with the run: on any exception of the
  caller they are terminated, and each worker exits by itself when its parent dies (SIGKILL, a crash).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import ctypes
import errno
import hashlib
import json
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from types import FrameType
from typing import IO, Any

from ipe_gym.atomic import naming

PARENT_POLL_SECONDS = 0.5


class OutputBusy(RuntimeError):
    """Another live run holds the output's lock."""


class Terminated(BaseException):
    """SIGTERM arrived; like KeyboardInterrupt it is no ``Exception``, so ``except Exception`` lets it pass."""


class CorruptFile(ValueError):
    """A file the run wrote before cannot be read back; the message names it."""


class OtherSettings(ValueError):
    """An output path holds a finished result of other settings (or a file that is not one). The
    message names what differs and ends with the way out every caller has, another ``--out``; the
    ``ipe-gym`` command adds its ``--overwrite`` where the command has that option."""


def first_line(exc: BaseException) -> str:
    """The first line of a library's error message (torch's and numpy's go on with advice that is
    not ours to give, e.g. to load a file unsafely), or the error's type if it has no message. A
    pickle that ``torch.load(weights_only=True)`` refused is named for what it holds."""
    if isinstance(exc, pickle.UnpicklingError):  # torch's first line offers to load it unsafely
        return "it does not read as tensors and plain values: damaged, or holding objects whose loading runs code"
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def user_error_message(exc: BaseException) -> str:
    """The one line a user mistake prints: the path first where the OS named one."""
    if isinstance(exc, OSError) and exc.filename and exc.strerror:
        if isinstance(exc, FileExistsError) and exc.strerror == os.strerror(errno.EEXIST):
            return f"{exc.filename} exists and is not a folder, where a folder is to be made"
        return f"{exc.filename}: {exc.strerror}"
    return str(exc)


EXIT_INTERRUPTED, EXIT_TERMINATED = 128 + signal.SIGINT, 128 + signal.SIGTERM  # 130, 143


# ---- locks -------------------------------------------------------------------------------------


def lock_path(output: str | Path) -> Path:
    """The lock file of an output file or folder: a hidden file beside it (not inside, so a folder's
    listing and a file's name stay as they are)."""
    output = Path(output).resolve()
    return output.parent / f".{output.name}.lock"


_held: dict[Path, list] = {}  # lock path -> [open file, depth]: re-entrant within one process
_held_guard = threading.Lock()


def _try_lock(stream: IO[Any]) -> bool:
    try:
        if sys.platform == "win32":
            import msvcrt

            stream.seek(0)
            msvcrt.locking(stream.fileno(), msvcrt.LK_NBLCK, 1)
        else:
            import fcntl

            fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except OSError:
        return False


def _holder(path: Path) -> str:
    try:
        info = json.loads(path.read_text() or "{}")
        return f"pid {info['pid']}: {info['command']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"


def _open_lock(path: Path, output: str | Path) -> IO[Any]:
    """The lock file, opened; an OS error names the output first, then its hidden lock file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        return open(path, "a+")
    except OSError as exc:
        exc.strerror = f"{exc.strerror} (its lock file {path})"
        raise naming(exc, output) from None


@contextlib.contextmanager
def output_lock(output: str | Path) -> Iterator[Path]:
    """Hold ``output``'s lock for the block, or raise :class:`OutputBusy` naming the holder.
    Nested use for the same output in one process is allowed (a command calling another)."""
    path = lock_path(output)
    with _held_guard:
        if path in _held:
            _held[path][1] += 1
            held_here = True
        else:
            held_here = False
    if not held_here:
        while True:
            stream = _open_lock(path, output)
            if not _try_lock(stream):
                stream.close()
                raise OutputBusy(
                    f"{output} is being written by another ipe-gym run ({_holder(path)}); "
                    "wait for it to finish, or use another --out"
                )
            # a releasing holder unlinks the file before unlocking: if ours was unlinked, lock the new one
            try:
                same = os.path.samestat(os.fstat(stream.fileno()), os.stat(path))
            except FileNotFoundError:
                same = False
            if same:
                break
            stream.close()
        stream.seek(0)
        stream.truncate()
        stream.write(json.dumps({"pid": os.getpid(), "command": " ".join(sys.argv)}))
        stream.flush()
        with _held_guard:
            _held[path] = [stream, 1]
    try:
        yield path
    finally:
        with _held_guard:
            entry = _held[path]
            entry[1] -= 1
            last = entry[1] == 0
            if last:
                del _held[path]
        if last:
            with contextlib.suppress(OSError):
                path.unlink()
            entry[0].close()


# ---- identity ----------------------------------------------------------------------------------


def setting_differences(stored: Mapping[str, Any], current: Mapping[str, Any], prefix: str = "") -> list[str]:
    """``"key: stored -> current"`` for every (dotted, nested) key whose value differs."""
    differences = []
    for key in sorted(set(stored) | set(current), key=str):
        name = f"{prefix}{key}"
        old, new = stored.get(key, "(not set)"), current.get(key, "(not set)")
        if isinstance(old, Mapping) and isinstance(new, Mapping):
            differences += setting_differences(old, new, prefix=f"{name}.")
        elif old != new:
            differences.append(f"{name}: {_short(old)} -> {_short(new)}")
    return differences


def settings_differ(stored: Mapping[str, Any], mine: Mapping[str, Any]) -> str:
    """What differs between settings read back (``stored``) and ``mine``, over ``mine``'s keys (one
    that ``stored`` lacks reads "(not set)"), as :func:`describe_differences` says it; "" if nothing.
    The one comparison behind every refusal of an output of other settings."""
    theirs = {key: stored.get(key, "(not set)") for key in mine}
    return "" if theirs == dict(mine) else describe_differences(theirs, mine)


def _short(value: Any, limit: int = 60) -> str:
    text = json.dumps(value, default=str) if not isinstance(value, str) else value
    return text if len(text) <= limit else text[: limit - 3] + "..."


def describe_differences(stored: Mapping[str, Any], current: Mapping[str, Any], limit: int = 5) -> str:
    differences = setting_differences(stored, current)
    more = f"; and {len(differences) - limit} more" if len(differences) > limit else ""
    return "; ".join(differences[:limit]) + more


def file_sha256(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_json(path: str | Path, what: str = "file") -> Any:
    """JSON of a file the run wrote; :class:`CorruptFile` naming the file if it is not JSON."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        raise CorruptFile(f"{what} {path} is corrupt ({exc}); delete it to start that run again") from None


# ---- interruption ------------------------------------------------------------------------------

_handler_owner: int | None = None
_interrupted_by: int | None = None


def _interrupt(signum: int, frame: FrameType | None) -> None:
    global _interrupted_by
    if os.getpid() != _handler_owner:
        # a process forked from the run, not yet past its own set-up: die as the signal means by default
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return
    if _interrupted_by is not None:
        return  # already unwinding: a second signal must not raise into the clean-up (or into a lock's internals)
    _interrupted_by = signum
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


@contextlib.contextmanager
def termination_as_exception() -> Iterator[None]:
    """Within the block SIGTERM raises :class:`Terminated` and SIGINT ``KeyboardInterrupt`` in the
    main thread, once: later signals are ignored while the first one unwinds. Elsewhere: no-op."""
    global _handler_owner, _interrupted_by
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _handler_owner, _interrupted_by = os.getpid(), None
    previous = {s: signal.signal(s, _interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _interrupted_by = None


# ---- workers -----------------------------------------------------------------------------------


def die_with_parent(parent_pid: int) -> None:
    """Make this process exit when ``parent_pid`` (its parent) dies, however it dies.

    On Linux the kernel sends SIGKILL at once (prctl PR_SET_PDEATHSIG). Everywhere a daemon thread
    also polls the parent pid: an orphan is re-parented, so its parent pid changes."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)  # the process's own symbols: libc's prctl among them
            PR_SET_PDEATHSIG = 1
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # it died before the line above took effect
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_SECONDS)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="ipe-gym-parent-watch", daemon=True).start()


def _start_worker(parent_pid: int, initializer: Callable[[], None] | None) -> None:
    # the parent decides what an interruption means: a Ctrl-C sent to the whole process group
    # must not kill workers mid-write, and a forked worker must not inherit the parent's handlers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent(parent_pid)
    if initializer is not None:
        initializer()


def _end_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Kill every worker process now (they may be mid-job) and reap them. SIGKILL, because a worker
    owns nothing to clean up (the parent writes every file) and one just forked may not yet have
    reset the handlers it inherited."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        with contextlib.suppress(Exception):
            process.kill()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(10)


@contextlib.contextmanager
def worker_pool(
    workers: int, initializer: Callable[[], None] | None = None
) -> Iterator[concurrent.futures.ProcessPoolExecutor]:
    """A ``ProcessPoolExecutor`` of ``workers`` processes that never outlives the block.

    Fork where there is one: workers then start without re-importing the caller's script (spawn
    runs an unguarded script again in every worker). If the block raises (KeyboardInterrupt,
    :class:`Terminated`, a failed job), pending jobs are cancelled and the workers killed, instead of
    the executor's default of waiting for every queued job."""
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context(method),
        initializer=_start_worker,
        initargs=(os.getpid(), initializer),
    )
    try:
        yield pool
    except BaseException:
        with _signals_deferred():  # a second Ctrl-C or SIGTERM must not cut the clean-up short
            _end_workers(pool)
            pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back for the block (POSIX); one that arrived is delivered after it."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def interruption_message(exc: BaseException) -> tuple[int, str]:
    """Exit code and message of an interrupted command."""
    name, code = ("SIGTERM", EXIT_TERMINATED) if isinstance(exc, Terminated) else ("SIGINT", EXIT_INTERRUPTED)
    return code, f"ipe-gym: interrupted by {name}; finished work is kept: run the same command again to resume"
