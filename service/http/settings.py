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

    @property
    def max_upload_bytes(self) -> int:
        """The body limit in bytes."""
        return int(self.max_upload_mb * MB)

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
