"""Run the service on uvicorn: ``serve(host, port, workers)`` (``sidebands serve``).

One uvicorn process serves HTTP on an asyncio event loop (uploads are I/O); ``workers`` is the
size of the process pool that does the CPU-bound work (:mod:`service.http.pool`), not a number
of uvicorn processes: each of those would start a pool of its own and warm it up.

Logs go to stderr: uvicorn's own, the pool's, and the access log, one JSON object per line
(:mod:`service.http.access_log`; uvicorn's access log is off, it would say the same less well).
When every worker has warmed up a line says where the page is and gives a ``curl`` command that
works as printed. Before that, when the workers will compile the numerical kernels (numba's cache
is cold, or the warm-up runs past :data:`COMPILE_NOTICE_AFTER_S`), a line says so: a cold start
is silent for about a minute otherwise, and looks ready when it is not.

The port is bound before anything starts, so a taken port is one line naming
``sidebands serve --port`` (an :class:`~diagnostics.errors.InputError`, exit status 2), not a
traceback. ``python -m service.http.server [--host] [--port] [--workers]`` does what
``sidebands serve`` does.
"""

from __future__ import annotations

import argparse
import copy
import errno
import os
import socket
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from service.http.settings import ServiceSettings

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000
#: Seconds after start-up without every worker warm before the compile line is printed even
#: though numba's cache looks warm (a stale cache recompiles). A warm start takes 2-3 s with
#: one worker on an idle machine; several workers on a busy one take a few seconds more.
COMPILE_NOTICE_AFTER_S = 10.0
COMPILING_MESSAGE = ("sidebands: compiling numerical kernels, first start only, about a minute "
                     "(the page and the API answer 503 until the ready line)")
#: The packages whose numba kernels the workers compile (``cache=True``) when they warm up.
KERNEL_PACKAGES = tuple(Path(__file__).resolve().parents[2] / name
                        for name in ("diagnostics", "simulator"))


def log_config(level: str = "info") -> dict[str, Any]:
    """uvicorn's logging configuration plus the service's loggers (``sidebands.*``)."""
    from uvicorn.config import LOGGING_CONFIG

    config = copy.deepcopy(LOGGING_CONFIG)
    config["formatters"]["json_line"] = {"format": "%(message)s"}
    config["handlers"]["json_line"] = {"formatter": "json_line", "class": "logging.StreamHandler",
                                       "stream": "ext://sys.stderr"}
    config["loggers"]["sidebands"] = {"handlers": ["default"], "level": level.upper(),
                                      "propagate": False}
    config["loggers"]["sidebands.access"] = {"handlers": ["json_line"], "level": "INFO",
                                             "propagate": False}
    return config


def ready_message(host: str, port: int, settings: ServiceSettings) -> str:
    """What a person reads when the service is ready: the page and a ``curl`` line."""
    from service.http.jobs import EXAMPLE_RECORDING

    shown_host = f"[{host}]" if ":" in host else host
    if host in ("0.0.0.0", "::"):
        shown_host = "127.0.0.1"
    base = f"http://{shown_host}:{port}"
    example = EXAMPLE_RECORDING
    try:
        example = example.relative_to(Path.cwd())
    except ValueError:
        pass
    key = " -H 'X-API-Key: YOUR_KEY'" if settings.api_keys else ""
    return (f"sidebands: ready on {base} (page {base}/, API documentation {base}/docs)\n"
            f"sidebands: try  curl{key} -F file=@{example} {base}/v1/diagnoses")


def kernel_cache_cold(packages: Sequence[Path] = KERNEL_PACKAGES,
                      cache_dir: str | None = None) -> bool:
    """Whether some module with cached numba kernels has no index file in numba's cache.

    numba keeps a module's cache beside it in ``__pycache__`` (``STEM.FUNCTION-LINE.pyXY.nbi``
    index files), or under ``NUMBA_CACHE_DIR`` when that is set (``cache_dir``, default the
    variable). A module that declares ``cache=True`` and has no index is compiled by every
    worker at its warm-up. An index left by an older version of the code is not detected here
    (numba recompiles it); :data:`COMPILE_NOTICE_AFTER_S` covers that case.
    """
    cache_dir = os.environ.get("NUMBA_CACHE_DIR") if cache_dir is None else cache_dir
    cached = Path(cache_dir) if cache_dir else None
    for package in packages:
        for module in package.rglob("*.py"):
            if "cache=True" not in module.read_text(errors="replace"):
                continue
            pattern = f"{module.stem}.*.nbi"
            where = cached if cached is not None else module.parent / "__pycache__"
            found = where.rglob(pattern) if cached is not None else where.glob(pattern)
            if next(iter(found), None) is None:
                return True
    return False


class StartupNotices:
    """The compile line (at most once, never after ready) and the ready message.

    The compile line is said at once when ``cold``, else when :meth:`arm`'s timer runs out
    before :meth:`ready` (the timer thread and the event loop share a lock, so the compile
    line never follows the ready message).
    """

    def __init__(self, say: Callable[[str], None], ready_text: str, *, cold: bool,
                 after_s: float = COMPILE_NOTICE_AFTER_S) -> None:
        self._say, self._ready_text, self._cold = say, ready_text, cold
        self._lock = threading.Lock()
        self._compiling_said = self._ready_said = False
        self._timer = threading.Timer(after_s, self.compiling)
        self._timer.daemon = True

    def arm(self) -> None:
        """Say the compile line now if the cache is cold, else start the timer."""
        if self._cold:
            self.compiling()
        else:
            self._timer.start()

    def compiling(self) -> None:
        with self._lock:
            if not (self._compiling_said or self._ready_said):
                self._compiling_said = True
                self._say(COMPILING_MESSAGE)

    def ready(self) -> None:
        with self._lock:
            self._ready_said = True
            self._timer.cancel()
            self._say(self._ready_text)

    def cancel(self) -> None:
        self._timer.cancel()


def listening_socket(host: str, port: int) -> socket.socket:
    """A TCP socket bound to ``host:port`` as uvicorn binds it (``SO_REUSEADDR``).

    Raises
    ------
    InputError
        The port is taken (or not ours to take, or the address is not this machine's): one line
        saying what to change.
    """
    from diagnostics.errors import InputError

    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            raise InputError(f"port {port} on {host} is taken (another service, or a "
                             f"`sidebands serve` still running); choose a free one with "
                             f"`sidebands serve --port {port + 1}` (`make run PORT={port + 1}`)"
                             ) from None
        if exc.errno == errno.EACCES:
            raise InputError(f"port {port} needs privileges to listen on; choose one above 1023 "
                             f"with `sidebands serve --port 8000` (`make run PORT=8000`)") from None
        raise InputError(f"cannot listen on {host}:{port} ({exc.strerror}); give an address "
                         f"of this machine with `sidebands serve --host 127.0.0.1` "
                         f"(`make run HOST=127.0.0.1`)") from None
    return sock


def serve(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, workers: int | None = None, *,
          settings: ServiceSettings | None = None, log_level: str = "info",
          say: Callable[[str], None] | None = None) -> None:
    """Serve the HTTP API until interrupted (Ctrl-C or SIGTERM stop it gracefully).

    Raises
    ------
    InputError
        A bad ``SIDEBANDS_*`` variable, ``workers`` below 1, or a port that is taken, before
        anything starts.

    Parameters
    ----------
    host, port : str, int
        Where to listen (default 127.0.0.1:8000: this machine only).
    workers : int, optional
        Worker processes for the CPU-bound work; default ``SIDEBANDS_WORKERS`` or the CPU count.
    settings : ServiceSettings, optional
        Default: from the ``SIDEBANDS_*`` environment variables.
    log_level : str
        uvicorn's and the service's log level (the access log is always on).
    say : callable, optional
        Receives the compile line and the ready message (default: print them on stderr).
    """
    import uvicorn

    from diagnostics.errors import InputError
    from service.http.app import create_app

    settings = settings if settings is not None else ServiceSettings.from_env()
    if workers is not None:
        if workers < 1:
            raise InputError(f"workers = {workers}: give at least 1 worker process")
        settings = settings.model_copy(update={"workers": workers})
    sock = listening_socket(host, port)
    announce = say or (lambda text: print(text, file=sys.stderr, flush=True))
    notices = StartupNotices(announce, ready_message(host, port, settings),
                             cold=settings.warmup and kernel_cache_cold())
    app = create_app(settings, on_ready=notices.ready)
    config = uvicorn.Config(app, host=host, port=port, access_log=False,
                            log_config=log_config(log_level), log_level=log_level,
                            timeout_graceful_shutdown=10)
    server = uvicorn.Server(config)
    notices.arm()
    try:
        server.run(sockets=[sock])
    finally:
        notices.cancel()
        sock.close()
    if not server.started:  # the lifespan failed: uvicorn has logged why (as uvicorn.run exits)
        sys.exit(3)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m service.http.server``: the same options as ``sidebands serve``."""
    from diagnostics.errors import InputError

    parser = argparse.ArgumentParser(prog="python -m service.http.server",
                                     description="Run the sidebands HTTP service.")
    parser.add_argument("--host", default=DEFAULT_HOST, help="address to listen on")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="port to listen on")
    parser.add_argument("--workers", type=int, help="worker processes (SIDEBANDS_WORKERS)")
    args = parser.parse_args(argv)
    try:
        serve(args.host, args.port, args.workers)
    except InputError as exc:
        print(f"sidebands serve: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
