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
   and those waiting get a worker in arrival order. One peer address may hold at most
   ``client_limit`` of those places, and the last ``reserved`` places go only to a client that
   holds none (:class:`ClientLimitError`, answered 429), so one client cannot fill the service.
4. *Workers that cannot be captured.* Each worker runs under a data-segment limit
   (``RLIMIT_DATA``, set before its warm-up), so an allocation past the cap raises
   :class:`MemoryError` in the job instead of taking the machine's memory; the parent also
   watches the worker's resident size while a job runs and kills it past the cap (memory the
   limit does not count). Either way the request gets :class:`WorkerMemoryError` (413) and the
   worker is replaced. After every job the worker reports its resident size (after returning
   freed memory to the system); one still past ``recycle_bytes`` is replaced before its next
   job, so one hostile upload does not leave a bloated worker to every later request.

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
import ctypes
import ctypes.util
import gc
import logging
import math
import multiprocessing
import os
import resource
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
#: Seconds between two looks at a running worker's resident size (the memory watchdog).
WATCH_INTERVAL_S = 0.25
#: A worker that dies mid-job while resident past this fraction of its cap is taken to have
#: died of memory (the kernel's OOM killer, or an allocator that aborts).
MEMORY_DEATH_FRACTION = 0.75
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


class ClientLimitError(Exception):
    """One client already holds as many places as it may (answered 429 with ``Retry-After``).

    Attributes
    ----------
    held : int
        Requests of this client in the service.
    limit : int
        The places it may hold: the per-client limit, or (``reserved``) those open to a client
        that already holds one.
    reserved : bool
        True when the refusal is for the places kept for clients that hold none.
    retry_after_s : int
        Seconds after which a retry is likely to find room.
    """

    def __init__(self, held: int, limit: int, *, reserved: bool, retry_after_s: int) -> None:
        super().__init__(f"client holds {held} of {limit} places")
        self.held, self.limit, self.reserved = held, limit, reserved
        self.retry_after_s = retry_after_s


class WorkerMemoryError(Exception):
    """A job needed more memory than a worker may use; its worker was replaced (answered 413).

    Attributes
    ----------
    limit_bytes : int
        The cap (``SIDEBANDS_WORKER_MEMORY_MB``).
    how : str
        What happened: an allocation refused in the worker, the watchdog, or the worker's death.
    """

    def __init__(self, limit_bytes: int, how: str) -> None:
        super().__init__(f"the job needed more than {limit_bytes} bytes ({how})")
        self.limit_bytes, self.how = limit_bytes, how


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
    #: Largest resident size (bytes) the watchdog saw during the current job.
    peak_rss: int = 0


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


def _worker_main(conn: Connection, warmup: Callable[[], Any] | None, nice: int = 0,
                 memory_limit: int | None = None, recycle_bytes: int | None = None) -> None:
    """A worker's life: cap its memory, warm up, say ready, then run one job per message until
    told to stop (or until a job runs out of memory: then it exits, to be replaced).

    Every reply is ``(kind, resident_bytes, *payload)``: ``ok`` with the result,
    ``input_error`` with the :class:`InputError`, ``memory`` with a summary, ``error`` with a
    summary and the traceback.
    """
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
    if memory_limit:
        _cap_memory(memory_limit)
    try:
        if warmup is not None:
            warmup()
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which logs it
        why = f"{type(exc).__name__}: {exc}"
        if isinstance(exc, MemoryError) and memory_limit:
            why += f" (the warm-up needs more than the worker memory cap, {memory_limit} bytes)"
        _reply(conn, ("failed", why, traceback.format_exc()))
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
        reply = _run_job(*message)
        if reply[0] == "memory":
            # The heap may be fragmented and some library state half-built: reply, then exit
            # (the parent replaces the worker), rather than serve the next job from it.
            _reply(conn, (reply[0], _resident_bytes() or 0, *reply[1:]))
            return
        if not _reply(conn, (reply[0], _settled_rss(recycle_bytes), *reply[1:])):
            return


def _run_job(fn: Callable[..., Any], args: tuple, kwargs: dict) -> tuple:
    """Run one job; its reply without the resident size."""
    try:
        return ("ok", fn(*args, **kwargs))
    except InputError as exc:  # pickles with its where and supply (errors.__reduce__)
        return ("input_error", exc)
    except MemoryError as exc:
        # Built after the handler has dropped the traceback (and the frames holding the large
        # arrays), so that the reply itself finds memory.
        summary = f"{type(exc).__name__}: {exc}"
    except BaseException as exc:  # noqa: BLE001 - a bug: the parent answers 500
        return ("error", f"{type(exc).__name__}: {exc}", traceback.format_exc())
    gc.collect()
    return ("memory", summary)


def _cap_memory(limit: int) -> None:
    """Limit this process's data segment (heap and private mappings) to ``limit`` bytes.

    ``RLIMIT_DATA`` counts what a job allocates (numpy arrays, the inflated bytes of a
    decompressor) but not the shared libraries and reserved address space ``RLIMIT_AS`` would,
    so the cap can sit close to the memory the worker may really use. A soft limit lowered
    within the hard one; an allocation past it fails with :class:`MemoryError`.
    """
    with contextlib.suppress(ValueError, OSError, AttributeError):
        _, hard = resource.getrlimit(resource.RLIMIT_DATA)
        if hard != resource.RLIM_INFINITY:
            limit = min(limit, hard)
        resource.setrlimit(resource.RLIMIT_DATA, (limit, hard))


def _settled_rss(recycle_bytes: int | None) -> int:
    """This process's resident size after a job; past ``recycle_bytes`` only after the garbage
    is collected and the allocator's free memory handed back (``malloc_trim``), so that a worker
    is recycled for memory it really keeps, not for what glibc holds on to."""
    rss = _resident_bytes() or 0
    if recycle_bytes and rss > recycle_bytes:
        gc.collect()
        _malloc_trim()
        rss = _resident_bytes() or 0
    return rss


def _malloc_trim() -> None:
    with contextlib.suppress(OSError, AttributeError, TypeError):
        name = ctypes.util.find_library("c")
        if name:
            ctypes.CDLL(name).malloc_trim(0)


def resident_bytes(pid: int) -> int | None:
    """Resident size of process ``pid`` in bytes (``/proc/<pid>/statm``); None when unknown."""
    try:
        with open(f"/proc/{pid}/statm", "rb") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def _resident_bytes() -> int | None:
    return resident_bytes(os.getpid())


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
    client_limit : int, optional
        Places one client (peer address) may hold; default: no limit.
    reserved : int
        Places only a client holding none may take.
    memory_limit : int, optional
        Each worker's memory cap, bytes (``RLIMIT_DATA`` and the resident-size watchdog).
    recycle_bytes : int, optional
        A worker resident past this after a job is replaced before its next one.
    """

    def __init__(self, size: int, *, queue_limit: int, timeout_s: float,
                 warmup: Callable[[], Any] | None = None, nice: int = 0,
                 client_limit: int | None = None, reserved: int = 0,
                 memory_limit: int | None = None, recycle_bytes: int | None = None) -> None:
        self.size = size
        self.client_limit = client_limit
        self.reserved = reserved
        self.memory_limit = memory_limit
        self.recycle_bytes = recycle_bytes
        self._by_client: collections.Counter[str] = collections.Counter()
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
    def admission(self, client: str | None = None) -> Iterator[None]:
        """Hold one of the ``size + queue_limit`` places of requests in the service.

        Taken when a request arrives, before its body is read, and held until it is answered,
        so that uploads in progress count too: at most ``size`` jobs run and ``queue_limit``
        more requests upload or wait, and the spool holds at most that many uploads.

        Parameters
        ----------
        client : str, optional
            Who asks (the peer address): it may hold at most ``client_limit`` places, and one
            that holds any may not take the last ``reserved``. None: not counted per client.

        Raises
        ------
        PoolBusyError
            Every place is taken (answered 503 at once, the body unread).
        ClientLimitError
            This client holds its share (answered 429 at once, the body unread).
        PoolClosedError
            The pool is shutting down.
        """
        if self._closed:
            raise PoolClosedError("the service is shutting down")
        places = self.size + self.queue_limit
        if self._admitted >= places:
            raise PoolBusyError(self._retry_after())
        held = self._by_client[client] if client is not None else 0
        if client is not None and self.client_limit is not None and held >= self.client_limit:
            raise ClientLimitError(held, self.client_limit, reserved=False,
                                   retry_after_s=self._retry_after())
        if held and self._admitted >= places - self.reserved:
            raise ClientLimitError(held, places - self.reserved, reserved=True,
                                   retry_after_s=self._retry_after())
        self._admitted += 1
        if client is not None:
            self._by_client[client] += 1
        token = _ADMITTED.set(True)
        try:
            yield
        finally:
            _ADMITTED.reset(token)
            self._admitted -= 1
            if client is not None:
                self._by_client[client] -= 1
                if not self._by_client[client]:
                    del self._by_client[client]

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
            reply = await self._watch(worker)
        except TimeoutError:
            self._retire(worker, "ran past the deadline")
            raise JobTimeoutError(self.timeout_s) from None
        except WorkerMemoryError:
            self._retire(worker, "grew past its memory cap")
            raise
        except (EOFError, OSError) as exc:
            self._retire(worker, "died during a job")
            if self.memory_limit and worker.peak_rss >= MEMORY_DEATH_FRACTION * self.memory_limit:
                raise WorkerMemoryError(self.memory_limit, f"the worker died holding "
                                        f"{worker.peak_rss} bytes") from exc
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
        kind, rss = reply[0], reply[1]
        if kind == "memory":
            self._retire(worker, "ran out of memory in a job")
            raise WorkerMemoryError(self.memory_limit or 0, reply[2])
        if self.recycle_bytes and rss > self.recycle_bytes:
            self._retire(worker, f"holds {rss / 2**20:.0f} MB after a job, past the recycling "
                                 f"threshold of {self.recycle_bytes / 2**20:.0f} MB")
        else:
            self._release(worker)
        if kind == "ok":
            return reply[2]
        if kind == "input_error":
            raise reply[2]
        raise JobFailedError(reply[2], reply[3])

    async def _watch(self, worker: _Worker) -> tuple:
        """Wait for the worker's reply until the deadline, looking at its resident size.

        Raises
        ------
        TimeoutError
            Past ``timeout_s``.
        WorkerMemoryError
            Resident past ``memory_limit`` (memory ``RLIMIT_DATA`` does not count, such as
            shared or file mappings written to).
        EOFError, OSError
            The worker died.
        """
        assert worker.pending is not None
        reply = asyncio.wrap_future(worker.pending)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.timeout_s
        worker.peak_rss = 0
        pid = worker.process.pid
        while True:
            remaining = deadline - loop.time()
            if remaining <= 0:
                raise TimeoutError
            done, _ = await asyncio.wait({reply}, timeout=min(WATCH_INTERVAL_S, remaining))
            if done:
                return reply.result()
            rss = resident_bytes(pid) if pid else None
            if rss is not None:
                worker.peak_rss = max(worker.peak_rss, rss)
                if self.memory_limit and rss > self.memory_limit:
                    raise WorkerMemoryError(self.memory_limit, f"resident {rss} bytes")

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
        process = self._context.Process(target=_worker_main,
                                        args=(child, self._warmup, self.nice, self.memory_limit,
                                              self.recycle_bytes),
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
