"""From exceptions to the service's error answers: status, a ``detail`` that says what to fix.

Library errors are :class:`~diagnostics.errors.InputError` (``reason``, ``where``, ``supply``):
422, the message the command line prints, with ``supply`` (the input that would fix it) named as
the form field or query parameter of the route instead of the command line's flag. Every other
error object is :class:`~service.http.schemas.ErrorResponse`.
"""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException

from diagnostics.errors import InputError
from service.http.pool import (
    ClientLimitError,
    JobFailedError,
    JobTimeoutError,
    PoolBusyError,
    PoolClosedError,
    WorkerLostError,
    WorkerMemoryError,
)

log = logging.getLogger("sidebands.service")

#: ``InputError.supply`` -> what to send, in the words of ``POST /v1/diagnoses``.
DIAGNOSIS_SUPPLY = {
    "gearset": "send the tables in the form field `gearset` (JSON, or TOML text; a scenario "
               "works)",
    "baseline": "send a healthy record of the same gearbox as the form field `baseline`",
    "topic": "name the channel in the form field `topic`",
    "axis": "give the form field `axis` (x, y or z)",
    "sensor": "give the [sensor] table in the form field `gearset`",
    "operating": "give the [operating] table in the form field `gearset`",
    "channel": "choose one with the form field `channel` (a name or a 0-based index)",
    "tachometer_channel": "choose one with the form field `tachometer_channel` (a name or a "
                          "0-based index)",
    "sample_rate_hz": "give it in the form field `sample_rate_hz` (Hz)",
    "units": "give the form field `units` (m/s^2, g, mm/s^2 ...)",
    "format": "send a CSV, MCAP, MATLAB .mat, TDMS, WAV or delimited-text recording",
}
#: The same for the JSON-scenario routes (``/v1/simulations``, ``/v1/modes``).
SCENARIO_SUPPLY = {
    "duration": "give the query parameter `duration_s`",
    "duration_s": "give the query parameter `duration_s`",
}


def input_error_detail(exc: InputError, supply_words: dict[str, str] | None = None) -> str:
    """The one-line ``detail`` of a library error: its message, then what to send."""
    text = str(exc)
    if exc.supply:
        hint = (supply_words or {}).get(exc.supply) or f"give `{exc.supply}`"
        text = f"{text}; {hint}"
    return text


def error_response(request: Request | None, status: int, detail: str,
                   headers: dict[str, str] | None = None) -> JSONResponse:
    """The error object with the request id (set by the access-log middleware)."""
    request_id = None
    if request is not None:
        request_id = request.scope.get("state", {}).get("request_id")
    return JSONResponse({"detail": detail, "request_id": request_id}, status_code=status,
                        headers=headers)


class RouteInputError(Exception):
    """An :class:`InputError` raised under a route, with the route's words for ``supply``."""

    def __init__(self, error: InputError, supply_words: dict[str, str]) -> None:
        super().__init__(str(error))
        self.error = error
        self.supply_words = supply_words


def install_error_handlers(app: FastAPI) -> None:
    """Answer every failure with the error object (``detail`` always a string)."""

    @app.exception_handler(HTTPException)
    async def _http(request: Request, exc: HTTPException) -> JSONResponse:
        return error_response(request, exc.status_code, str(exc.detail),
                              dict(exc.headers) if exc.headers else None)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        # Only query parameters and headers are validated by FastAPI here (bodies are read by
        # the routes): a malformed request, 400.
        err = exc.errors()[0] if exc.errors() else {}
        loc = [str(p) for p in err.get("loc", ())]
        where = f"{loc[0]} parameter `{'.'.join(loc[1:])}`" if len(loc) > 1 else "the request"
        given = err.get("input")
        shown = f" (given {given!r})" if given is not None and not isinstance(given, dict) else ""
        return error_response(request, 400, f"{where}: {err.get('msg', 'invalid')}{shown}")

    @app.exception_handler(InputError)
    async def _input(request: Request, exc: InputError) -> JSONResponse:
        return error_response(request, 422, input_error_detail(exc))

    @app.exception_handler(RouteInputError)
    async def _route_input(request: Request, exc: RouteInputError) -> JSONResponse:
        return error_response(request, 422, input_error_detail(exc.error, exc.supply_words))

    @app.exception_handler(PoolBusyError)
    async def _busy(request: Request, exc: PoolBusyError) -> JSONResponse:
        return error_response(request, 503, f"every worker is busy and the queue is full "
                                            f"(SIDEBANDS_QUEUE_LIMIT); retry after "
                                            f"{exc.retry_after_s} s",
                              {"Retry-After": str(exc.retry_after_s)})

    @app.exception_handler(ClientLimitError)
    async def _client_limit(request: Request, exc: ClientLimitError) -> JSONResponse:
        if exc.reserved:
            text = (f"you already have {exc.held} request(s) in this service and the places "
                    "left are kept for clients with none (SIDEBANDS_RESERVED_PLACES)")
        else:
            text = (f"you already have {exc.held} request(s) in this service, as many as one "
                    f"client may (SIDEBANDS_MAX_REQUESTS_PER_CLIENT = {exc.limit})")
        return error_response(request, 429, f"{text}; wait for one to be answered, or retry "
                                            f"after {exc.retry_after_s} s",
                              {"Retry-After": str(exc.retry_after_s)})

    @app.exception_handler(WorkerMemoryError)
    async def _memory(request: Request, exc: WorkerMemoryError) -> JSONResponse:
        log.warning("job over the worker memory cap: %s", exc)
        return error_response(request, 413, f"the work this request needs is more memory than "
                                            f"a worker may use ({exc.limit_bytes / 2**20:.0f} MB, "
                                            "SIDEBANDS_WORKER_MEMORY_MB); the worker was "
                                            "replaced; send a shorter record")

    @app.exception_handler(PoolClosedError)
    async def _closed(request: Request, exc: PoolClosedError) -> JSONResponse:
        return error_response(request, 503, "the service is shutting down; retry shortly",
                              {"Retry-After": "5"})

    @app.exception_handler(JobTimeoutError)
    async def _timeout(request: Request, exc: JobTimeoutError) -> JSONResponse:
        return error_response(request, 504, f"the work ran past this service's limit of "
                                            f"{exc.timeout_s:g} s (SIDEBANDS_REQUEST_TIMEOUT_S) "
                                            "and was stopped; send a shorter record or ask for "
                                            "a shorter simulation")

    @app.exception_handler(WorkerLostError)
    async def _lost(request: Request, exc: WorkerLostError) -> JSONResponse:
        log.error("%s", exc)
        return error_response(request, 503, "the worker running this request stopped (out of "
                                            "memory?); it is being replaced: retry",
                              {"Retry-After": "5"})

    @app.exception_handler(JobFailedError)
    async def _failed(request: Request, exc: JobFailedError) -> JSONResponse:
        log.error("job failed: %s\n%s", exc, exc.remote_traceback)
        return error_response(request, 500, f"internal error ({exc}); this is a bug: please "
                                            "report it with the request id")

    @app.exception_handler(Exception)
    async def _bug(request: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error")
        return error_response(request, 500, f"internal error ({type(exc).__name__}); this is a "
                                            "bug: please report it with the request id")
