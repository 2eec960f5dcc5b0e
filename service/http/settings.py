"""The service's settings, read once from ``SIDEBANDS_*`` environment variables.

Every variable, its unit and default (also listed in ``docs/service.md``):

``SIDEBANDS_API_KEYS``
    Comma-separated keys accepted in the ``X-API-Key`` header; unset or empty: no key needed.
``SIDEBANDS_MAX_UPLOAD_MB`` (64)
    Largest request body, MB of 2**20 bytes, multipart overhead included.
``SIDEBANDS_REQUEST_TIMEOUT_S`` (60)
    Longest a worker may spend on one request, s; past it the job is cut off and the worker
    process replaced (waiting in the queue does not count).
``SIDEBANDS_WORKERS`` (the CPU count)
    Worker processes for reading, analysis and simulation.
``SIDEBANDS_QUEUE_LIMIT`` (32)
    Requests that may be in the service beyond one per worker (uploading or waiting for a
    worker); one more is answered 503 with ``Retry-After``.
``SIDEBANDS_SPOOL_DIR`` (the system's temporary directory)
    Where uploads and simulation output are spooled (a private subdirectory is made).
``SIDEBANDS_MAX_SIMULATION_S`` (60)
    Longest kept record ``POST /v1/simulations`` makes, s.
``SIDEBANDS_MAX_SIMULATION_SAMPLES`` (2000000)
    Most samples of one simulated record, every channel counted.
``SIDEBANDS_MAX_SIMULATION_STEPS`` (20000000)
    Most integrator steps of one simulation, start-up transient included.
``SIDEBANDS_WORKER_NICE`` (10)
    How much lower the workers' CPU priority is than the server's (``nice``), so that uploads
    and health stay prompt while every core analyses.
``SIDEBANDS_WARMUP`` (1)
    ``0`` skips the numba warm-up (for tests of the service itself).

Hostile clients and captured workers (the reasons for each default are in ``docs/service.md``):

``SIDEBANDS_UPLOAD_MIN_RATE_KB_S`` (16)
    Slowest a request body may arrive, kB (2**10 bytes) per second, averaged from the start of
    the body: past ``SIDEBANDS_UPLOAD_GRACE_S + received / rate`` the request is answered 408.
``SIDEBANDS_UPLOAD_GRACE_S`` (5)
    Seconds a body may take before the minimum rate applies (connection set-up, slow start).
``SIDEBANDS_MAX_REQUESTS_PER_CLIENT`` (twice the workers, at least 4)
    Requests one peer address may have in the service at once; one more is answered 429.
``SIDEBANDS_RESERVED_PLACES`` (one place in eight, rounded down)
    Places only a client with no request in the service may take.
``SIDEBANDS_WORKER_MEMORY_MB`` (0.8 x the machine's memory / (workers + 1))
    Each worker's data-segment limit (``RLIMIT_DATA``) and resident-size watchdog, MB; a job
    past it is answered 413 and its worker replaced. ``0``: no cap.
``SIDEBANDS_WORKER_RECYCLE_MB`` (three quarters of the cap, at most 1024)
    A worker resident past this after a job (and after returning freed memory to the system) is
    replaced before its next job, MB. ``0``: never.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from diagnostics.errors import InputError

MB = 2**20


class ServiceSettings(BaseModel):
    """Validated, immutable settings of one service instance.

    Parameters
    ----------
    api_keys : tuple of str
        Keys accepted in the ``X-API-Key`` header; empty: no key needed.
    max_upload_mb : float
        Largest request body in MB (2**20 bytes), enforced while the body is read.
    request_timeout_s : float
        Longest a worker may spend on one request (s), queueing not counted.
    upload_idle_timeout_s : float
        Longest wait for the next part of a request body (s): a stalled upload holds a place
        in the service, so it is refused with 408 after this.
    workers : int
        Worker processes of the pool.
    queue_limit : int
        Requests that may be in the service beyond one per worker (uploading or waiting);
        past it the service answers 503.
    spool_dir : Path, optional
        Where uploads and simulation output are spooled (a private subdirectory is made).
    max_simulation_s : float
        Longest kept record a simulation request may ask for (s).
    max_simulation_samples : int
        Most samples (``duration_s * sample_rate_hz``) of one simulated record.
    max_simulation_steps : int
        Most integrator steps of one simulation, start-up transient included (the work).
    worker_nice : int
        Added to the workers' nice value: the event loop preempts the analyses.
    warmup : bool
        Compile or load the numba kernels in every worker before health says ``ok``.
    upload_min_rate_kb_s : float
        Slowest average rate of a request body (kB/s, 2**10 bytes) once ``upload_grace_s`` have
        passed; a slower body is refused 408 and its place freed.
    upload_grace_s : float
        Seconds a body may take before the minimum rate applies.
    max_requests_per_client : int, optional
        Requests one peer address may have in the service at once (default
        :attr:`client_limit`).
    reserved_places : int, optional
        Places kept for clients with no request in the service (default
        :attr:`places_reserved`).
    worker_memory_mb : float, optional
        Memory cap of each worker, MB (default :attr:`worker_memory_bytes`); 0: none.
    worker_recycle_mb : float, optional
        Resident size after a job past which a worker is replaced, MB (default
        :attr:`worker_recycle_bytes`); 0: never.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    api_keys: tuple[str, ...] = ()
    max_upload_mb: float = Field(default=64.0, gt=0.0)
    request_timeout_s: float = Field(default=60.0, gt=0.0)
    upload_idle_timeout_s: float = Field(default=30.0, gt=0.0)
    workers: int = Field(default_factory=lambda: os.cpu_count() or 1, ge=1, le=256)
    queue_limit: int = Field(default=32, ge=0)
    spool_dir: Path | None = None
    max_simulation_s: float = Field(default=60.0, gt=0.0)
    max_simulation_samples: int = Field(default=2_000_000, ge=2)
    max_simulation_steps: int = Field(default=20_000_000, ge=1)
    worker_nice: int = Field(default=10, ge=0, le=19)
    warmup: bool = True
    # -- hostile clients and captured workers (docs/service.md gives each default's reason) --
    upload_min_rate_kb_s: float = Field(default=16.0, gt=0.0)
    upload_grace_s: float = Field(default=5.0, ge=0.0)
    max_requests_per_client: int | None = Field(default=None, ge=1)
    reserved_places: int | None = Field(default=None, ge=0)
    worker_memory_mb: float | None = Field(default=None, ge=0.0)
    worker_recycle_mb: float | None = Field(default=None, ge=0.0)

    @property
    def max_upload_bytes(self) -> int:
        """The body limit in bytes."""
        return int(self.max_upload_mb * MB)

    @property
    def places(self) -> int:
        """Requests the service holds at once: one per worker plus the queue."""
        return self.workers + self.queue_limit

    @property
    def client_limit(self) -> int:
        """Requests one peer address may have in the service at once.

        Default ``max(4, 2 * workers)``: enough for one client to keep every worker busy with a
        job queued behind each (all the throughput it can get), and no more, so the other
        places stay for other clients.
        """
        if self.max_requests_per_client is not None:
            return self.max_requests_per_client
        return max(4, 2 * self.workers)

    @property
    def places_reserved(self) -> int:
        """Places only a client with no request in the service may take.

        Default ``places // 8`` (4 of the default 34): a newcomer finds a place even when a few
        clients hold all the others; a small configuration (under 8 places) keeps none.
        """
        if self.reserved_places is not None:
            return self.reserved_places
        return self.places // 8

    @property
    def worker_memory_bytes(self) -> int | None:
        """Each worker's memory cap in bytes, ``None`` for none.

        Default ``0.8 * M / (workers + 1)`` with ``M`` the memory of the machine (or of the
        container, :func:`machine_memory_bytes`): every worker at its cap together with the
        server process (counted as one more) still leaves a fifth of the memory to the system.
        """
        if self.worker_memory_mb is not None:
            return int(self.worker_memory_mb * MB) or None
        total = machine_memory_bytes()
        return int(0.8 * total / (self.workers + 1)) if total else None

    @property
    def worker_recycle_bytes(self) -> int | None:
        """Resident size after a job past which a worker is replaced, ``None`` for never.

        Default: three quarters of the cap, at most 1 GiB. A warm worker holds 300-400 MB and a
        diagnosis of the bundled example leaves it within a few MB of that; a worker that keeps
        more than 1 GiB after a job holds memory no next job needs, and one past three quarters
        of its cap has too little left for the next.
        """
        if self.worker_recycle_mb is not None:
            return int(self.worker_recycle_mb * MB) or None
        cap = self.worker_memory_bytes
        return min(1024 * MB, cap * 3 // 4) if cap else 1024 * MB

    @property
    def upload_min_rate_bytes_s(self) -> float:
        """The minimum body rate in bytes per second."""
        return self.upload_min_rate_kb_s * 1024

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> ServiceSettings:
        """Settings from ``SIDEBANDS_*`` variables; unset ones keep their defaults.

        Raises
        ------
        InputError
            A variable that does not parse, naming it and what would work.
        """
        env = os.environ if environ is None else environ
        values: dict[str, object] = {}
        keys = env.get("SIDEBANDS_API_KEYS")
        if keys is not None:
            values["api_keys"] = tuple(k.strip() for k in keys.split(",") if k.strip())
        for field, name, kind in _NUMERIC:
            raw = env.get(name)
            if raw is not None and raw.strip():
                values[field] = _number(name, raw, kind)
        spool = env.get("SIDEBANDS_SPOOL_DIR")
        if spool:
            values["spool_dir"] = Path(spool)
        warm = env.get("SIDEBANDS_WARMUP")
        if warm is not None and warm.strip():
            if warm.strip().lower() not in ("0", "1", "true", "false", "yes", "no"):
                raise InputError(f"{warm!r}: give 1 (warm up) or 0 (skip)", "SIDEBANDS_WARMUP")
            values["warmup"] = warm.strip().lower() in ("1", "true", "yes")
        try:
            return cls(**values)
        except ValueError as exc:  # pydantic's ValidationError: name the variable
            err = exc.errors()[0]  # type: ignore[attr-defined]
            field = str(err["loc"][0]) if err.get("loc") else ""
            raise InputError(f"{err['msg']} (given {err.get('input')!r})",
                             _VARIABLE.get(field, field)) from None


_NUMERIC = (
    ("max_upload_mb", "SIDEBANDS_MAX_UPLOAD_MB", float),
    ("request_timeout_s", "SIDEBANDS_REQUEST_TIMEOUT_S", float),
    ("upload_idle_timeout_s", "SIDEBANDS_UPLOAD_IDLE_TIMEOUT_S", float),
    ("workers", "SIDEBANDS_WORKERS", int),
    ("queue_limit", "SIDEBANDS_QUEUE_LIMIT", int),
    ("max_simulation_s", "SIDEBANDS_MAX_SIMULATION_S", float),
    ("max_simulation_samples", "SIDEBANDS_MAX_SIMULATION_SAMPLES", int),
    ("max_simulation_steps", "SIDEBANDS_MAX_SIMULATION_STEPS", int),
    ("worker_nice", "SIDEBANDS_WORKER_NICE", int),
    ("upload_min_rate_kb_s", "SIDEBANDS_UPLOAD_MIN_RATE_KB_S", float),
    ("upload_grace_s", "SIDEBANDS_UPLOAD_GRACE_S", float),
    ("max_requests_per_client", "SIDEBANDS_MAX_REQUESTS_PER_CLIENT", int),
    ("reserved_places", "SIDEBANDS_RESERVED_PLACES", int),
    ("worker_memory_mb", "SIDEBANDS_WORKER_MEMORY_MB", float),
    ("worker_recycle_mb", "SIDEBANDS_WORKER_RECYCLE_MB", float),
)
_VARIABLE = {field: name for field, name, _ in _NUMERIC}


def _number(name: str, raw: str, kind: type) -> float | int:
    try:
        value = kind(raw.strip())
    except ValueError:
        what = "a whole number" if kind is int else "a number"
        raise InputError(f"{raw!r} is not {what}", name) from None
    if kind is float and not math.isfinite(value):
        raise InputError(f"{raw!r}: give a finite number", name)
    return value


def machine_memory_bytes() -> int | None:
    """The memory this process may use: the machine's, or its cgroup's limit when lower.

    A container sees the host's memory in ``sysconf``; its own limit is the cgroup's
    (``memory.max`` in cgroup v2, ``memory.limit_in_bytes`` in v1). ``None`` when unknown.
    """
    try:
        total: int | None = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        total = None
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            raw = Path(path).read_text().strip()
        except OSError:
            continue
        if raw.isdigit() and (total is None or int(raw) < total):
            total = int(raw)
    return total
