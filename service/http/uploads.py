"""Request bodies: the size limit enforced while reading, and multipart forms streamed to disk.

* :class:`BodyLimitMiddleware` (ASGI) refuses a declared ``Content-Length`` over the limit with
  413 *before* the application runs, so not one byte of such a body is read; a body without a
  length (chunked) is counted as it arrives and refused 413 as soon as it crosses the limit.
  uvicorn has no body limit. Starlette's ``RequestBodyLimitMiddleware`` would only refuse once the
  route starts reading (after authentication, say) and answers in plain text, not with the
  service's error object.
* :func:`read_form` parses ``multipart/form-data`` as it streams in (python-multipart's push
  parser), writing each file part straight to a file in the request's spool directory and keeping
  only its first :data:`SNIFF_BYTES` in memory (to tell the format), so an upload is never held
  whole in memory. Text fields are kept, up to :data:`MAX_TEXT_FIELD_BYTES`.
* The format of an upload is told from its first bytes by
  :func:`diagnostics.recordings.sniff_format` (the client's content type is ignored).
"""

from __future__ import annotations

import asyncio
import json
import math
import shutil
import tempfile
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from python_multipart.exceptions import MultipartParseError
from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.exceptions import HTTPException
from starlette.requests import ClientDisconnect, Request
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.http.multipart_limits import check_boundary

#: Bytes of each uploaded file kept in memory to sniff its format.
SNIFF_BYTES = 4096
#: Largest text form field (a gear set is a few hundred bytes; a whole scenario a few kB).
MAX_TEXT_FIELD_BYTES = 1 << 20


# -- the body limit ---------------------------------------------------------------------------

class BodyTooLarge(HTTPException):
    """A request body over the limit (answered 413 by the service's error handler)."""

    def __init__(self, limit_bytes: int) -> None:
        super().__init__(413, too_large_detail(limit_bytes))


def too_large_detail(limit_bytes: int) -> str:
    """The 413 ``detail``: the limit and what to send instead."""
    return (f"the request body is larger than this service accepts ({limit_bytes} bytes, "
            f"SIDEBANDS_MAX_UPLOAD_MB = {limit_bytes / 2**20:g}); send a shorter record, or "
            "the record as MCAP, which is several times smaller than CSV")


class BodyLimitMiddleware:
    """Refuse request bodies over ``max_bytes`` with 413, before or while they are read.

    Parameters
    ----------
    app : ASGI application
    max_bytes : int
        Largest body accepted, in bytes (multipart overhead included).
    """

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = _content_length(scope)
        if declared == -1:
            await _send_error(scope, send, 400, "the Content-Length header is not a whole "
                                                "number of bytes; send the body's length, or "
                                                "none (chunked)")
            return
        if declared is not None and declared > self.max_bytes:
            # Refused on the header alone: not one byte of the body is read, and the connection
            # is closed after the answer (a client that sent Expect: 100-continue, as curl does
            # for large bodies, never sends it).
            await _send_error(scope, send, 413, too_large_detail(self.max_bytes))
            return
        seen = 0
        started = False

        async def counted_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    raise BodyTooLarge(self.max_bytes)
            return message

        async def tracked_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counted_receive, tracked_send)
        except BodyTooLarge as exc:
            # Normally the route's exception handler answers (and uvicorn then reads and drops
            # the rest of the body, so the client sees the answer instead of a reset); this
            # catches a body read outside any route.
            if started:
                raise
            await _send_error(scope, send, 413, exc.detail)


def _content_length(scope: Scope) -> int | None:
    for name, value in scope.get("headers", ()):
        if name == b"content-length":
            try:
                n = int(value)
            except ValueError:
                return -1
            return n if n >= 0 else -1
    return None


async def _send_error(scope: Scope, send: Send, status: int, detail: str) -> None:
    request_id = scope.get("state", {}).get("request_id")
    body = json.dumps({"detail": detail, "request_id": request_id}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close")]})
    await send({"type": "http.response.body", "body": body})


# -- multipart forms --------------------------------------------------------------------------

class FormError(HTTPException):
    """A multipart body that cannot be used (400 malformed, 422 unusable field)."""


@dataclass
class UploadedFile:
    """One file part of a form, spooled to ``path``.

    Attributes
    ----------
    field : str
        The form field.
    filename : str or None
        The client's file name (only for messages; the format is sniffed).
    path : Path
        The spool file.
    size : int
        Bytes received.
    head : bytes
        The first :data:`SNIFF_BYTES` bytes.
    """

    field: str
    filename: str | None
    path: Path
    size: int = 0
    head: bytes = b""

    @property
    def label(self) -> str:
        """How messages name this upload: ``file 'planet1.mcap'``."""
        return f"{self.field} {self.filename!r}" if self.filename else self.field


@dataclass
class Form:
    """A parsed multipart form: files spooled to disk, text fields in memory."""

    files: dict[str, UploadedFile] = field(default_factory=dict)
    fields: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class BodyPace:
    """How fast a request body must arrive (the service settings of that name).

    Attributes
    ----------
    idle_timeout_s : float
        Longest wait for the next part of the body, s.
    min_rate_bytes_s : float or None
        Slowest average rate, bytes/s, counted from the start of the body once ``grace_s`` have
        passed: the body is refused when ``received < min_rate_bytes_s * (elapsed - grace_s)``.
        ``None``: no rate (only the idle timeout).
    grace_s : float
        Seconds before the rate applies.
    """

    idle_timeout_s: float
    min_rate_bytes_s: float | None = None
    grace_s: float = 0.0

    @classmethod
    def of(cls, settings: Any) -> BodyPace:
        """The pace of a :class:`~service.http.settings.ServiceSettings`."""
        return cls(settings.upload_idle_timeout_s, settings.upload_min_rate_bytes_s,
                   settings.upload_grace_s)

    def due(self, started: float, received: int) -> float:
        """The loop time by which the next byte must have arrived, at the minimum rate."""
        if self.min_rate_bytes_s is None:
            return math.inf
        return started + self.grace_s + received / self.min_rate_bytes_s


async def body_chunks(request: Request, pace: BodyPace | float) -> AsyncIterator[bytes]:
    """The request body as it arrives, refused 408 when it stalls or arrives too slowly.

    A request holds its place in the service (:meth:`~service.http.pool.WorkerPool.admission`)
    while its body is read, so a client that stops sending (a stalled network) must not hold it
    for ever, and neither may one that sends a byte now and then (slow-loris): the idle timeout
    alone restarts on every byte. So the body must also keep up an average rate: after
    ``received`` bytes the next must arrive by ``grace_s + received / min_rate`` s from the start
    of the body, a total time that grows with the body's size. uvicorn times out idle
    keep-alive connections, not a body that stops or dribbles half-way.

    Parameters
    ----------
    request : Request
    pace : BodyPace or float
        The limits; a number is an idle timeout alone (s).

    Raises
    ------
    FormError
        408 (with ``Connection: close``, which frees the connection too) when the body stalls
        for ``idle_timeout_s`` or falls behind the minimum rate.
    """
    if not isinstance(pace, BodyPace):
        pace = BodyPace(float(pace))
    loop = asyncio.get_running_loop()
    started = loop.time()
    received = 0
    stream = request.stream().__aiter__()
    while True:
        now = loop.time()
        behind = pace.due(started, received) - now < pace.idle_timeout_s
        wait = max(0.0, pace.due(started, received) - now) if behind else pace.idle_timeout_s
        try:
            chunk = await asyncio.wait_for(stream.__anext__(), wait)
        except StopAsyncIteration:
            return
        except TimeoutError:
            raise FormError(408, _slow_detail(pace, received, loop.time() - started) if behind
                            else f"no part of the body arrived for {pace.idle_timeout_s:g} s; "
                                 "send the whole request without pausing",
                            headers={"Connection": "close"}) from None
        received += len(chunk)
        yield chunk


def _slow_detail(pace: BodyPace, received: int, elapsed_s: float) -> str:
    """The 408 ``detail`` of a body that fell behind the minimum rate."""
    rate = pace.min_rate_bytes_s or 0.0
    return (f"the request body arrives too slowly: {received} bytes in {elapsed_s:.1f} s, under "
            f"this service's minimum of {rate / 1024:g} kB/s (SIDEBANDS_UPLOAD_MIN_RATE_KB_S) "
            f"after {pace.grace_s:g} s of grace (SIDEBANDS_UPLOAD_GRACE_S); send the whole "
            "request at once, over a faster link")


async def read_form(request: Request, directory: Path, *, file_fields: tuple[str, ...],
                    text_fields: tuple[str, ...], pace: BodyPace | float) -> Form:
    """Stream a ``multipart/form-data`` body into ``directory`` as it arrives.

    Parameters
    ----------
    request : Request
    directory : Path
        The request's own spool directory (removed by the caller afterwards).
    file_fields, text_fields : tuple of str
        The fields the route takes; any other is refused, so a misspelt field is not silently
        ignored.
    pace : BodyPace or float
        How fast the body must arrive (:func:`body_chunks`); a number is an idle timeout (s).

    Raises
    ------
    FormError
        400: not multipart, no boundary, a malformed or truncated body, a part without a name,
        an unknown or repeated field. 408: the body stalled or arrived too slowly. 422: a text
        field that is not UTF-8 or too long.
    BodyTooLarge
        From the body limit, as soon as the body crosses it.
    """
    ctype, params = parse_options_header(request.headers.get("content-type"))
    if ctype != b"multipart/form-data":
        raise FormError(400, "send the recording as a multipart/form-data body (curl -F "
                             f"file=@RECORD.mcap), not {ctype.decode('latin-1') or 'no body type'}")
    boundary = params.get(b"boundary")
    if not boundary:
        raise FormError(400, "the multipart/form-data Content-Type has no boundary parameter")
    check_boundary(boundary)
    allowed = file_fields + text_fields
    form = Form()
    state = _PartState()

    def on_part_begin() -> None:
        state.headers = {}

    def on_header_field(data: bytes, start: int, end: int) -> None:
        state.header_name += data[start:end]

    def on_header_value(data: bytes, start: int, end: int) -> None:
        state.header_value += data[start:end]

    def on_header_end() -> None:
        state.headers[state.header_name.lower()] = state.header_value
        state.header_name, state.header_value = b"", b""

    def on_headers_finished() -> None:
        disposition, options = parse_options_header(state.headers.get(b"content-disposition"))
        name = options.get(b"name")
        if disposition != b"form-data" or name is None:
            raise FormError(400, "a multipart part has no Content-Disposition: form-data; "
                                 "name=... header")
        field_name = name.decode("utf-8", "replace")
        if field_name not in allowed:
            raise FormError(400, f"unknown form field {field_name[:40]!r}; this route takes "
                                 f"{', '.join(allowed)}")
        if field_name in form.files or field_name in form.fields or field_name == state.name:
            raise FormError(400, f"the form field {field_name!r} is given twice; give it once")
        state.name = field_name
        filename = options.get(b"filename")
        if field_name in file_fields:
            upload = UploadedFile(field_name,
                                  filename.decode("utf-8", "replace") if filename else None,
                                  directory / field_name)
            state.upload = upload
            state.fh = open(upload.path, "wb")  # noqa: SIM115 - closed by _flush or finally
            state.opened.append(state.fh)
        else:
            state.text = bytearray()

    def on_part_data(data: bytes, start: int, end: int) -> None:
        chunk = data[start:end]
        if state.upload is not None:
            upload = state.upload
            if len(upload.head) < SNIFF_BYTES:
                upload.head += chunk[: SNIFF_BYTES - len(upload.head)]
            upload.size += len(chunk)
            state.writes.append((state.fh, chunk))
            return
        state.text += chunk
        if len(state.text) > MAX_TEXT_FIELD_BYTES:
            raise FormError(422, f"the form field {state.name!r} is longer than "
                                 f"{MAX_TEXT_FIELD_BYTES} bytes; it takes a small JSON object")

    def on_part_end() -> None:
        if state.upload is not None:
            state.writes.append((state.fh, None))
            form.files[state.upload.field] = state.upload
        elif state.name is not None:
            try:
                form.fields[state.name] = bytes(state.text).decode("utf-8")
            except UnicodeDecodeError:
                raise FormError(422, f"the form field {state.name!r} is not UTF-8 text") from None
        state.reset()

    def on_end() -> None:
        state.ended = True

    parser = MultipartParser(boundary, {
        "on_part_begin": on_part_begin, "on_header_field": on_header_field,
        "on_header_value": on_header_value, "on_header_end": on_header_end,
        "on_headers_finished": on_headers_finished, "on_part_data": on_part_data,
        "on_part_end": on_part_end, "on_end": on_end})
    try:
        async for chunk in body_chunks(request, pace):
            if chunk:
                parser.write(chunk)
                await _flush(state.writes)
        parser.finalize()
        await _flush(state.writes)
    except MultipartParseError as exc:
        raise FormError(400, f"malformed multipart/form-data body: {exc}; send it with a "
                             "multipart client (curl -F, requests files=, a browser form)") from None
    except ClientDisconnect:
        raise FormError(400, "the client went away before the whole body arrived") from None
    finally:
        state.writes.clear()
        if any(not fh.closed for fh in state.opened):
            await asyncio.to_thread(_close_all, state.opened)
    if not state.ended:
        raise FormError(400, "the multipart/form-data body ends before its closing boundary "
                             "(truncated upload?); send the whole body")
    return form


@dataclass
class _PartState:
    headers: dict[bytes, bytes] = field(default_factory=dict)
    header_name: bytes = b""
    header_value: bytes = b""
    name: str | None = None
    upload: UploadedFile | None = None
    fh: BinaryIO | None = None
    text: bytearray = field(default_factory=bytearray)
    ended: bool = False
    #: File writes the parser's callbacks asked for, in order (``None``: close the file).
    writes: list[tuple[BinaryIO, bytes | None]] = field(default_factory=list)
    #: Every spool file opened, closed at the end whatever happened.
    opened: list[BinaryIO] = field(default_factory=list)

    def reset(self) -> None:
        self.name, self.upload, self.fh, self.text = None, None, None, bytearray()


async def _flush(writes: list[tuple[BinaryIO, bytes | None]]) -> None:
    """Carry out the queued spool writes in a thread, in order, and empty the queue.

    Never on the event loop: a ``write`` to the spool can block for a long time in the kernel
    when the disk is busy (dirty-page throttling), and 16 uploads at once wrote 18 MB there
    while health probes waited behind them.
    """
    if not writes:
        return
    batch = writes.copy()
    writes.clear()
    await asyncio.to_thread(_write_all, batch)


def _write_all(batch: list[tuple[BinaryIO, bytes | None]]) -> None:
    for fh, data in batch:
        if data is None:
            fh.close()
        else:
            fh.write(data)


def _close_all(files: list[BinaryIO]) -> None:
    for fh in files:
        fh.close()


# -- spool directories ------------------------------------------------------------------------

def request_spool(root: Path) -> Path:
    """A fresh private directory under the service's spool root for one request's files."""
    return Path(tempfile.mkdtemp(prefix="req-", dir=root))


def remove_spool(directory: Path) -> None:
    """Remove a request's spool directory and everything in it (never raises)."""
    shutil.rmtree(directory, ignore_errors=True)
