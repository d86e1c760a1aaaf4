"""Work too long for a control cycle, done in another process while the loop goes on.

A fit of the depth profile takes 30-100 ms, a particle filter longer, the first call of a numba
kernel 0.3-7 s; a robot on its own clock is answered every 4-12 ms. So on such a robot the
controller hands that work to one worker process (``python -m pegtube.control._offloop_worker``)
and keeps commanding the robot meanwhile; its answer is used when it arrives. A thread would not
do: numpy, scipy and numba code hold the interpreter lock for long stretches (the loop was
measured up to 36 ms late with the arc fits in a thread).

The worker is a plain subprocess with pickled jobs on its stdin and answers on its stdout, not
``multiprocessing``: a spawned pool re-imports the user's main script in the child, which breaks
any script without a ``__main__`` guard. It loads every kernel an episode can use before it says
it is ready (:func:`pegtube.control.warmup.warm_kernels`). If it cannot be started, the work runs
in a thread of this process (late cycles are then likely, and measured).

A worker that dies is replaced, never from inside the loop: :func:`prestart` (before an episode's
link connects) starts a new one and waits for it; a job submitted mid-episode starts the new one
from a helper thread and waits for it in the loop's ``hold_while`` (the robot holding, every check
on: 0.3-1 s with the kernel cache warm) instead of running in a thread of the loop's process.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import os
import pickle
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, InvalidStateError, ThreadPoolExecutor
from typing import Any

from pegtube.control.realtime import feeds_the_loop, forget_helper, helps_the_loop, loads_before_the_loop

#: how long :func:`prestart` waits for the worker to load its kernels by default [s] (an empty
#: numba cache compiles them: about 11 s on 2 cores)
READY_TIMEOUT_S = 60.0


class Worker:
    """One worker subprocess; jobs are answered in order."""

    def __init__(self, *, before_the_loop: bool = False) -> None:
        """``before_the_loop``: no control loop runs yet (:func:`prestart`'s worker): it loads its
        kernels at nice 0 and takes its place beside the loop once it is ready."""
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        self._proc = subprocess.Popen([sys.executable, "-m", "pegtube.control._offloop_worker"],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        self._placed = not before_the_loop
        if before_the_loop:
            loads_before_the_loop(self._proc.pid)
        else:
            helps_the_loop(self._proc.pid)
        self._pending: deque[Future[Any]] = deque()
        self._lock = threading.Lock()
        self.ready = threading.Event()
        #: kernel signatures it compiled rather than loaded from numba's cache (known once ready)
        self.compiled: int | None = None
        self.answered = 0
        reader = threading.Thread(target=self._read, name="pegtube-offloop", daemon=True)
        reader.start()
        feeds_the_loop(reader)  # it takes the interpreter lock to hand over each answer
        atexit.register(self.close)

    @property
    def alive(self) -> bool:
        return self._proc.poll() is None

    def _read(self) -> None:
        out = self._proc.stdout
        assert out is not None
        try:
            while True:
                kind, value = pickle.load(out)
                if kind == "ready":
                    self.compiled = value if isinstance(value, int) else None
                    if not self._placed:
                        helps_the_loop(self._proc.pid)
                        self._placed = True
                    self.ready.set()
                    continue
                with self._lock:
                    fut = self._pending.popleft()
                    self.answered += 1
                # a job cancelled meanwhile (its hold timed out, a partial turn's fit no longer
                # needed) still gets its answer: dropped here. Once it raised InvalidStateError,
                # which ended this thread and left a live worker that answered no one again
                with contextlib.suppress(InvalidStateError):
                    if kind == "ok":
                        fut.set_result(value)
                    else:
                        fut.set_exception(value if isinstance(value, BaseException)
                                          else RuntimeError(f"the worker process failed: {value}"))
        except Exception:  # the worker exited (EOF) or the stream broke: fail what is pending
            with self._lock:
                pending, self._pending = list(self._pending), deque()
            if self._proc.poll() is None:  # alive, but its answers can no longer be read: end it,
                self._proc.kill()          # so that the next job goes to a new one
            with contextlib.suppress(subprocess.TimeoutExpired):
                self._proc.wait(timeout=1.0)
            forget_helper(self._proc.pid)
            for fut in pending:
                if not fut.done():
                    fut.set_exception(RuntimeError(f"the worker process ended{self.how_it_ended()}"))

    def how_it_ended(self) -> str:
        """`` (killed by signal 9)``, `` (exit status 1)``, or nothing while it runs."""
        rc = self._proc.poll()
        if rc is None:
            return ""
        return f" (killed by signal {-rc})" if rc < 0 else f" (exit status {rc})"

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Future[Any]:
        fut: Future[Any] = Future()
        with self._lock:
            if self._proc.poll() is not None:
                fut.set_exception(RuntimeError(f"the worker process ended{self.how_it_ended()}"))
                return fut
            self._pending.append(fut)
            stdin = self._proc.stdin
            assert stdin is not None
            try:
                pickle.dump((fn, args, kwargs), stdin)
                stdin.flush()
            except OSError as exc:
                self._pending.pop()
                fut.set_exception(RuntimeError(f"the worker process does not take jobs: {exc}"))
        return fut

    def close(self) -> None:
        if self._proc.stdin is not None and not self._proc.stdin.closed:
            with contextlib.suppress(OSError):
                self._proc.stdin.close()
        try:
            self._proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(timeout=2.0)
        forget_helper(self._proc.pid)
        if self._proc.stdout is not None:
            self._proc.stdout.close()


_state = threading.Lock()
_current: Worker | None = None
_tried = False
_replacing: Future[Worker | None] | None = None


def start_worker(*, before_the_loop: bool = False) -> Worker | None:
    """A new worker process; None if it cannot be started."""
    try:
        return Worker(before_the_loop=before_the_loop)
    except OSError:
        return None


def worker(*, before_the_loop: bool = False) -> Worker | None:
    """This process's worker, started on first use (``before_the_loop``: see :class:`Worker`);
    None if it cannot be started. It may have died since (``alive``): :func:`prestart` and
    :func:`submit` replace it."""
    global _current, _tried
    with _state:
        if not _tried:
            _tried = True
            _current = start_worker(before_the_loop=before_the_loop)
        return _current


@functools.lru_cache(maxsize=1)
def _threads() -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=1, thread_name_prefix="pegtube-offloop-thread")


def _replace(*, before_the_loop: bool = False) -> Worker | None:
    """Start a worker in place of a dead one (call outside the control loop)."""
    global _current, _replacing
    new = start_worker(before_the_loop=before_the_loop)
    with _state:
        if new is not None:
            old, _current = _current, new
            if old is not None:
                atexit.unregister(old.close)
                old.close()
        _replacing = None
    return new


def prestart(wait_s: float | None = READY_TIMEOUT_S) -> bool:
    """Start the worker now (before the link connects), or a new one if it has died, and wait
    until it has loaded its kernels.

    Returns whether it is ready (False: not within ``wait_s``, or it cannot be started; jobs then
    wait for it, or run in a thread).
    """
    w = worker(before_the_loop=True)
    if w is not None and not w.alive:
        w = _replace(before_the_loop=True)
    if w is None:
        return False
    if wait_s is None:
        return w.ready.is_set()
    t_end = time.monotonic() + wait_s
    while not w.ready.wait(0.05):
        if not w.alive or time.monotonic() > t_end:
            return False
    return True


def _forward(src: Future[Any], dst: Future[Any]) -> None:
    """``dst`` gets ``src``'s result or exception (unless it was cancelled meanwhile)."""
    def done(f: Future[Any]) -> None:
        with contextlib.suppress(InvalidStateError):
            exc = f.exception()
            if exc is not None:
                dst.set_exception(exc)
            else:
                dst.set_result(f.result())
    src.add_done_callback(done)


def _run_into(fut: Future[Any], fn: Callable[[], Any]) -> None:
    try:
        fut.set_result(fn())
    except BaseException as exc:
        fut.set_exception(exc)


def replacement() -> Future[Worker | None]:
    """The worker being started in place of a dead one, from a helper thread (started now if it is
    not under way): safe to call from inside the loop."""
    global _replacing
    with _state:
        if _replacing is None:
            _replacing = Future()
            threading.Thread(target=_run_into, args=(_replacing, _replace), name="pegtube-offloop-restart",
                             daemon=True).start()
        return _replacing


def _via_replacement(fn: Callable[..., Any], args: tuple[Any, ...], kwargs: dict[str, Any]) -> Future[Any]:
    """The job, for the worker that is being started in place of a dead one (from a helper
    thread: a process is not forked from inside the loop)."""
    rep = replacement()
    out: Future[Any] = Future()

    def started(f: Future[Worker | None]) -> None:
        w = None if f.exception() is not None else f.result()
        if w is None or not w.alive:
            with contextlib.suppress(InvalidStateError):
                out.set_exception(RuntimeError("the worker process ended and a new one could not be started"))
            return
        if not out.cancelled():
            _forward(w.submit(fn, *args, **kwargs), out)

    rep.add_done_callback(started)
    return out


def submit(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Future[Any]:
    """``fn(*args, **kwargs)`` off the control loop: in the worker process (``fn`` and its arguments
    must pickle); in a new one if it has died; in a thread if none can be started."""
    w = worker()
    if w is not None and w.alive:
        return w.submit(fn, *args, **kwargs)
    if w is not None:
        return _via_replacement(fn, args, kwargs)
    return _threads().submit(fn, *args, **kwargs)
