"""The worker pool: CPU-bound jobs in processes started at start-up, one pipe per worker.

Why hand-written. The service needs three things from its pool that the standard library's
pools do not give:

1. *A deadline per job that frees the worker.* ``concurrent.futures.ProcessPoolExecutor`` cannot
   stop a job once it runs (``Future.cancel`` only withdraws pending ones), does not say which
   process runs it, and killing one of its processes breaks the whole executor
   (``BrokenProcessPool`` fails every other job in flight). ``multiprocessing.Pool`` only stops
   *waiting* on a timeout, and its ``terminate`` ends all workers. A numba kernel cannot be
   interrupted from inside either, so the only way to stop a runaway analysis is to kill its
   process. Here every worker is one :class:`multiprocessing.Process` with its own duplex
   :func:`multiprocessing.Pipe`: the job past its deadline is answered as timed out, its
   process is killed (SIGKILL) and a replacement spawned, and the other workers never notice.
2. *Warm-up before readiness.* Each worker compiles or loads the numba kernels (it diagnoses the
   bundled example, :func:`service.http.jobs.warm_up`) before it takes work, and the pool knows
   when all have (``/v1/health`` says ``ok`` only then); a replacement warms up before it joins.
3. *A bounded, fair wait.* At most ``size + queue_limit`` requests are in the service at once
   (uploading, waiting or running, :meth:`WorkerPool.admission`); one more is refused at once
   (:class:`PoolBusyError`, answered 503 with ``Retry-After``) instead of queueing without end,
   and those waiting get a worker in arrival order.

The event loop never blocks on a pipe: the wait for a worker's reply runs in a thread
(``conn.recv`` returns, or raises ``EOFError`` the moment the worker dies). Workers are started
with the ``spawn`` method: the server process runs an event loop and threads, which ``fork`` would
copy in an undefined state. Jobs are module-level functions (pickled by reference) and their
arguments small (paths of spooled files, parsed JSON), so nothing large crosses the pipe on the
way in; results are JSON bytes or the path of an output file.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import contextvars
import logging
import math
import multiprocessing
import os
import signal
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Any

from diagnostics.errors import InputError

log = logging.getLogger("sidebands.pool")

#: Longest a worker may take to warm up (cold numba cache: every kernel compiled, ~1 min on a
#: loaded two-core machine).
WARMUP_TIMEOUT_S = 600.0
#: Seconds before a replacement that failed to warm up is tried again.
RESPAWN_DELAY_S = 5.0
#: Seconds a worker gets to exit on its own at shutdown before it is killed.
EXIT_GRACE_S = 5.0
#: Whether the running task already holds a place (:meth:`WorkerPool.admission`).
_ADMITTED: contextvars.ContextVar[bool] = contextvars.ContextVar("sidebands_admitted",
                                                                default=False)
#: The thread counts a worker sets to 1 (one compute thread per worker process).
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "NUMBA_NUM_THREADS")


class PoolBusyError(Exception):
    """Every worker is busy and ``queue_limit`` requests already wait (answered 503).

    Attributes
    ----------
    retry_after_s : int
        Seconds after which a retry is likely to find room (the queue's expected drain time).
    """

    def __init__(self, retry_after_s: int) -> None:
        super().__init__(f"all workers busy; retry after {retry_after_s} s")
        self.retry_after_s = retry_after_s


class JobTimeoutError(Exception):
    """A job ran past the pool's deadline; its worker was killed and is being replaced."""

    def __init__(self, timeout_s: float) -> None:
        super().__init__(f"the job ran past {timeout_s:g} s and was stopped")
        self.timeout_s = timeout_s


class WorkerLostError(Exception):
    """A worker died during a job (killed from outside, or out of memory)."""


class JobFailedError(Exception):
    """A job raised something other than :class:`InputError`: a bug; carries the traceback."""

    def __init__(self, summary: str, remote_traceback: str) -> None:
        super().__init__(summary)
        self.remote_traceback = remote_traceback


class PoolClosedError(Exception):
    """The pool is shutting down."""


@dataclass
class _Worker:
    number: int
    process: BaseProcess
    conn: Connection
    ready: bool = False
    jobs: int = 0
    #: The thread blocked in ``conn.recv``; the pipe is closed only after it returns, so that
    #: the descriptor is never reused under a pending read.
    pending: Future | None = None


@dataclass
class PoolStats:
    """What the pool is doing (for health and the benchmark)."""

    size: int
    ready: int
    idle: int
    waiting: int
    admitted: int
    replaced: int
    pids: list[int] = field(default_factory=list)


def _worker_main(conn: Connection, warmup: Callable[[], Any] | None, nice: int = 0) -> None:
    """A worker's life: warm up, say ready, then run one job per message until told to stop."""
    # Ctrl-C in the terminal reaches the whole process group; the server decides when workers
    # stop (it sends None), so a worker does not die mid-job on the user's interrupt.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # One compute thread per worker: the pool already has one worker per core, and BLAS or
    # numba threads on top would oversubscribe them (set before the jobs import numpy).
    for variable in THREAD_VARIABLES:
        os.environ.setdefault(variable, "1")
    if nice:
        # Below the server's priority: when the cores are all busy with analyses, the event
        # loop (uploads, health) still gets the CPU the moment it needs it.
        with contextlib.suppress(OSError):
            os.nice(nice)
    try:
        if warmup is not None:
            warmup()
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which logs it
        _reply(conn, ("failed", f"{type(exc).__name__}: {exc}", traceback.format_exc()))
        return
    if not _reply(conn, ("ready", os.getpid())):
        return
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        fn, args, kwargs = message
        try:
            reply: tuple = ("ok", fn(*args, **kwargs))
        except InputError as exc:  # pickles with its where and supply (errors.__reduce__)
            reply = ("input_error", exc)
        except BaseException as exc:  # noqa: BLE001 - a bug: the parent answers 500
            reply = ("error", f"{type(exc).__name__}: {exc}", traceback.format_exc())
        if not _reply(conn, reply):
            return


def _reply(conn: Connection, message: tuple) -> bool:
    """Send to the parent; False when it is gone (shut down, or gave up on this worker)."""
    try:
        conn.send(message)
    except (BrokenPipeError, EOFError, OSError):
        return False
    except Exception as exc:  # noqa: BLE001 - a reply that does not pickle: pickled before
        # anything is written, so the pipe is clean; say so instead of dying
        return _reply(conn, ("error", f"the job's reply cannot be sent ({exc})",
                             traceback.format_exc()))
    return True


class WorkerPool:
    """A fixed number of warm worker processes, a bounded FIFO of waiting jobs, job deadlines.

    Parameters
    ----------
    size : int
        Worker processes.
    queue_limit : int
        Requests admitted beyond one per worker (uploading or waiting for one); another one
        raises :class:`PoolBusyError`.
    timeout_s : float
        Longest a job may run in its worker (waiting in the queue does not count).
    warmup : callable, optional
        Module-level function each worker runs before it takes work.
    nice : int
        How much lower than the server's the workers' scheduling priority is (``os.nice``).
    """

    def __init__(self, size: int, *, queue_limit: int, timeout_s: float,
                 warmup: Callable[[], Any] | None = None, nice: int = 0) -> None:
        self.size = size
        self.nice = nice
        self.queue_limit = queue_limit
        self.timeout_s = timeout_s
        self._warmup = warmup
        self._context = multiprocessing.get_context("spawn")
        # One thread per worker blocks in conn.recv (job replies and warm-up), plus spares for
        # the replacements that warm up while the killed worker's thread winds down.
        self._threads = ThreadPoolExecutor(max_workers=2 * size + 2,
                                           thread_name_prefix="sidebands-pool")
        self._idle: collections.deque[_Worker] = collections.deque()
        self._waiters: collections.deque[asyncio.Future[_Worker]] = collections.deque()
        self._workers: dict[int, _Worker] = {}
        self._numbers = 0
        self._replaced = 0
        self._initial_ready = 0
        self._ready = asyncio.Event()
        self._warmups: set[asyncio.Task] = set()
        self._closed = False
        self._admitted = 0
        self.warmup_error: str | None = None
        # Mean job time (s), for the Retry-After estimate; updated as jobs finish.
        self._mean_job_s = 1.0

    # -- life cycle -------------------------------------------------------------------------

    async def start(self) -> None:
        """Spawn the workers and return at once; :attr:`ready` turns true when all have warmed."""
        for _ in range(self.size):
            await self._spawn(initial=True)

    @property
    def ready(self) -> bool:
        """All workers started at start-up have warmed up."""
        return self._ready.is_set()

    async def wait_ready(self, timeout_s: float | None = None) -> bool:
        """Wait until :attr:`ready` (or ``timeout_s``); returns whether it is."""
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._ready.wait(), timeout_s)
        return self.ready

    async def close(self) -> None:
        """Stop every worker (a running job is abandoned) and fail the waiting requests."""
        self._closed = True
        for task in list(self._warmups):
            task.cancel()
        while self._waiters:
            fut = self._waiters.popleft()
            if not fut.done():
                fut.set_exception(PoolClosedError("the service is shutting down"))
        loop = asyncio.get_running_loop()
        workers = list(self._workers.values())
        self._workers.clear()
        self._idle.clear()
        for w in workers:
            with contextlib.suppress(OSError, ValueError):
                w.conn.send(None)
        await loop.run_in_executor(self._threads, _reap, workers)
        self._threads.shutdown(wait=False, cancel_futures=True)

    def stats(self) -> PoolStats:
        """A snapshot of the pool."""
        return PoolStats(size=self.size, ready=sum(w.ready for w in self._workers.values()),
                         idle=len(self._idle), waiting=len(self._waiters),
                         admitted=self._admitted, replaced=self._replaced,
                         pids=[w.process.pid for w in self._workers.values() if w.process.pid])

    # -- running jobs -----------------------------------------------------------------------

    @contextlib.contextmanager
    def admission(self) -> Iterator[None]:
        """Hold one of the ``size + queue_limit`` places of requests in the service.

        Taken when a request arrives, before its body is read, and held until it is answered,
        so that uploads in progress count too: at most ``size`` jobs run and ``queue_limit``
        more requests upload or wait, and the spool holds at most that many uploads.

        Raises
        ------
        PoolBusyError
            Every place is taken (answered 503 at once, the body unread).
        PoolClosedError
            The pool is shutting down.
        """
        if self._closed:
            raise PoolClosedError("the service is shutting down")
        if self._admitted >= self.size + self.queue_limit:
            raise PoolBusyError(self._retry_after())
        self._admitted += 1
        token = _ADMITTED.set(True)
        try:
            yield
        finally:
            _ADMITTED.reset(token)
            self._admitted -= 1

    async def run(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """Run ``fn(*args, **kwargs)`` in a worker and return its result.

        Called inside :meth:`admission` (the routes), or on its own, when it takes a place
        itself.

        Raises
        ------
        PoolBusyError
            Called on its own with every place taken.
        JobTimeoutError
            The job ran past ``timeout_s`` (its worker is replaced).
        InputError
            Raised by the job (bad input), as it was raised there.
        JobFailedError, WorkerLostError
            A bug in the job, or its process died.
        """
        if not _ADMITTED.get():
            with self.admission():
                return await self.run(fn, *args, **kwargs)
        worker = await self._acquire()
        started = time.monotonic()
        try:
            worker.conn.send((fn, args, kwargs))
            worker.pending = self._threads.submit(worker.conn.recv)
            reply = await asyncio.wait_for(asyncio.wrap_future(worker.pending), self.timeout_s)
        except TimeoutError:
            self._retire(worker, "ran past the deadline")
            raise JobTimeoutError(self.timeout_s) from None
        except (EOFError, OSError) as exc:
            self._retire(worker, "died during a job")
            raise WorkerLostError(f"worker {worker.number} died during the job") from exc
        except BaseException:
            # Cancelled (shutdown) or anything unexpected: nobody will read the reply, so the
            # worker's state is unknown; replace it rather than hand it to the next job.
            self._retire(worker, "was abandoned mid-job")
            raise
        worker.pending = None
        elapsed = time.monotonic() - started
        self._mean_job_s += 0.2 * (elapsed - self._mean_job_s)
        worker.jobs += 1
        self._release(worker)
        kind = reply[0]
        if kind == "ok":
            return reply[1]
        if kind == "input_error":
            raise reply[1]
        raise JobFailedError(reply[1], reply[2])

    async def _acquire(self) -> _Worker:
        if self._closed:
            raise PoolClosedError("the service is shutting down")
        if self._idle:
            return self._idle.popleft()
        fut: asyncio.Future[_Worker] = asyncio.get_running_loop().create_future()
        self._waiters.append(fut)
        try:
            return await fut
        except asyncio.CancelledError:
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                self._release(fut.result())  # handed a worker just as we were cancelled
            with contextlib.suppress(ValueError):
                self._waiters.remove(fut)
            raise

    def _release(self, worker: _Worker) -> None:
        if self._closed or worker.number not in self._workers:
            return
        while self._waiters:
            fut = self._waiters.popleft()
            if not fut.done():
                fut.set_result(worker)
                return
        self._idle.append(worker)

    def _retry_after(self) -> int:
        # Everyone ahead (uploading, waiting and running) shares the workers at the mean job time.
        ahead = self._admitted
        return max(1, min(60, math.ceil(self._mean_job_s * ahead / self.size)))

    # -- workers ----------------------------------------------------------------------------

    async def _spawn(self, *, initial: bool) -> None:
        parent, child = self._context.Pipe(duplex=True)
        self._numbers += 1
        process = self._context.Process(target=_worker_main, args=(child, self._warmup, self.nice),
                                        name=f"sidebands-worker-{self._numbers}", daemon=True)
        loop = asyncio.get_running_loop()
        await loop.run_in_executor(self._threads, process.start)
        child.close()  # the parent's copy: recv sees EOF as soon as the worker dies
        worker = _Worker(self._numbers, process, parent)
        self._workers[worker.number] = worker
        task = asyncio.create_task(self._await_warm(worker, initial))
        self._warmups.add(task)
        task.add_done_callback(self._warmups.discard)

    async def _await_warm(self, worker: _Worker, initial: bool) -> None:
        started = time.monotonic()
        worker.pending = self._threads.submit(worker.conn.recv)
        try:
            reply = await asyncio.wait_for(asyncio.wrap_future(worker.pending), WARMUP_TIMEOUT_S)
        except (TimeoutError, EOFError, OSError) as exc:
            reply = ("failed", f"no ready signal ({type(exc).__name__})", "")
        except asyncio.CancelledError:
            _kill(worker)
            raise
        worker.pending = None
        if reply[0] != "ready":
            self.warmup_error = reply[1]
            log.error("worker %d failed to warm up: %s\n%s", worker.number, reply[1], reply[2])
            self._workers.pop(worker.number, None)
            _kill(worker)
            if not initial and not self._closed:
                # A replacement that fails (say, out of memory for a moment) is tried again, so
                # the pool does not shrink for good; an initial one leaves health 'starting'
                # with the reason, for the operator.
                await asyncio.sleep(RESPAWN_DELAY_S)
                await self._spawn(initial=False)
            return
        worker.ready = True
        log.info("worker %d (pid %s) ready after %.1f s", worker.number, reply[1],
                 time.monotonic() - started)
        self._release(worker)
        if initial:
            self._initial_ready += 1
            if self._initial_ready == self.size:
                self._ready.set()

    def _retire(self, worker: _Worker, why: str) -> None:
        log.warning("worker %d (pid %s) %s; replacing it", worker.number, worker.process.pid, why)
        self._workers.pop(worker.number, None)
        _kill(worker)
        self._threads.submit(worker.process.join, EXIT_GRACE_S)  # no zombie left behind
        if self._closed:
            return
        self._replaced += 1
        task = asyncio.create_task(self._spawn(initial=False))
        self._warmups.add(task)
        task.add_done_callback(self._warmups.discard)


def _kill(worker: _Worker) -> None:
    """SIGKILL the worker; close its pipe once no thread reads it (the read sees EOF first)."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        worker.process.kill()

    def close(_: object = None) -> None:
        with contextlib.suppress(OSError):
            worker.conn.close()

    if worker.pending is not None and not worker.pending.done():
        worker.pending.add_done_callback(close)
    else:
        close()


def _reap(workers: list[_Worker]) -> None:
    deadline = time.monotonic() + EXIT_GRACE_S
    for w in workers:
        w.process.join(max(0.0, deadline - time.monotonic()))
        if w.process.is_alive():
            _kill(w)
            w.process.join(1.0)
        elif w.pending is None or w.pending.done():
            with contextlib.suppress(OSError):
                w.conn.close()
