"""What recording readers and writers accept, what messages call it, and which format it holds.

A *source* (what a reader takes) is a path (``str`` or path-like), the file's content as
``bytes``, ``bytearray`` or ``memoryview``, or a binary file object open for reading (an open
file, ``io.BytesIO``, a spooled upload); a *target* (what a writer takes) is a path or a binary
file object open for writing. The format is named (``"csv"`` or ``"mcap"``), or for paths taken
from the extension, or sniffed from the first bytes (:func:`sniff_format`).

Error messages about a source are the same whatever form it comes in; only the ``where`` that
prefixes them differs: the path, or the ``name`` the caller gives (an upload's file name), or
the file object's own ``name``, else ``"<bytes>"`` / ``"<file object>"``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import BinaryIO, TypeAlias

from diagnostics.errors import RecordingError
from diagnostics.recordings.formats import READ_FORMAT_TABLE

#: A reader's input: a path, the file's bytes, or a binary file object.
Source: TypeAlias = str | os.PathLike[str] | bytes | bytearray | memoryview | BinaryIO
#: A writer's output: a path or a binary file object.
Target: TypeAlias = str | os.PathLike[str] | BinaryIO

#: The file formats written and read, by the extension of their paths.
EXTENSIONS = {".csv": "csv", ".mcap": "mcap"}
#: Every format read, by extension: the contract's and the acquisition formats (a ``.csv``
#: whose header is not the contract's is read as delimited text, see ``file_io``), from the
#: one table of formats.
READ_EXTENSIONS = {ext: f.name for f in READ_FORMAT_TABLE for ext in f.extensions}
#: The formats a reader can be told to read.
READ_FORMATS = tuple(f.name for f in READ_FORMAT_TABLE)
#: How each binary acquisition format starts: a MAT v5 header's text (MATLAB "MAT-File
#: Format"), the v7.3 header's, the HDF5 signature (a v7.3 file without its header), the TDMS
#: lead-in tag (NI, "TDMS File Format Internal Structure").
MAGIC_FORMATS = ((b"MATLAB 5.0 MAT-file", "mat"), (b"MATLAB 7.3 MAT-file", "mat"),
                 (b"\x89HDF\r\n\x1a\n", "mat"), (b"TDSm", "tdms"))
#: The 8 bytes every MCAP file starts and ends with (MCAP specification, "Magic").
MCAP_MAGIC = b"\x89MCAP0\r\n"
#: Bytes :func:`sniff_format` needs at most: the MCAP magic, or a CSV header's first cell after
#: a byte-order mark and blanks.
SNIFF_BYTES = 256

_BOM = b"\xef\xbb\xbf"


def is_path(source: object) -> bool:
    """Whether ``source`` names a file (``str`` or path-like) rather than holding its content."""
    return isinstance(source, str | os.PathLike)


def is_bytes(source: object) -> bool:
    """Whether ``source`` is the content itself (``bytes``, ``bytearray``, ``memoryview``)."""
    return isinstance(source, bytes | bytearray | memoryview)


def describe(source: object, name: str | None = None) -> str:
    """What messages call ``source``: ``name`` when given, else its path, else a file object's
    own name, else ``"<bytes>"`` or ``"<file object>"``.

    ``name`` wins over a path so that a file read from a temporary path (an upload spooled by
    the service) is named as its user knows it.

    Raises
    ------
    TypeError
        ``source`` is none of a path, bytes or a file object (a programming error).
    """
    if name is not None:
        return str(name)
    if is_path(source):
        return str(source)
    if is_bytes(source):
        return "<bytes>"
    if not (hasattr(source, "read") or hasattr(source, "write")):
        raise TypeError(f"a recording is read from a path, bytes or a binary file object, not "
                        f"{type(source).__name__}")
    own = getattr(source, "name", None)
    return own if isinstance(own, str) else "<file object>"


def buffer_of(source: bytes | bytearray | memoryview | BinaryIO, where: str) -> memoryview:
    """The content of a bytes-like source or the rest of a file object, as a byte memoryview
    (no copy for contiguous bytes-like objects).

    Raises
    ------
    RecordingError
        The file object cannot be read (the operating system's reason).
    TypeError
        A text-mode file object (a programming error: open it with ``"rb"``).
    """
    if is_bytes(source):
        view = memoryview(source)
        return view.cast("B") if view.c_contiguous else memoryview(view.tobytes())
    try:
        data = source.read()  # type: ignore[union-attr]
    except OSError as exc:
        raise io_error(exc, where, "read") from None
    if not isinstance(data, bytes | bytearray | memoryview):
        raise TypeError(f"{where}: the file object returned {type(data).__name__}, not bytes; "
                        "open it in binary mode ('rb')")
    return memoryview(data).cast("B")


def head_of(source: Source, where: str) -> bytes:
    """The first :data:`SNIFF_BYTES` of a source, leaving a file object where it was.

    A file object must be seekable; the caller reads a non-seekable one whole first.

    Raises
    ------
    RecordingError
        The file cannot be opened or read (the operating system's reason).
    """
    try:
        if is_path(source):
            with open(source, "rb") as fh:  # type: ignore[arg-type]
                return fh.read(SNIFF_BYTES)
        if is_bytes(source):
            return bytes(memoryview(source).cast("B")[:SNIFF_BYTES])  # type: ignore[arg-type]
        start = source.tell()  # type: ignore[union-attr]
        head = source.read(SNIFF_BYTES)  # type: ignore[union-attr]
        source.seek(start)  # type: ignore[union-attr]
        return bytes(head)
    except OSError as exc:
        raise io_error(exc, where, "read") from None


def sniff_format(head: bytes) -> str | None:
    """The recording format of a file from its first bytes, or None when it is neither.

    Parameters
    ----------
    head : bytes
        The start of the file (the first :data:`SNIFF_BYTES` are enough). Its end counts as the
        end of the CSV header's first cell, so pass the whole file when it is shorter.

    Returns
    -------
    {"mcap", "csv", "mat", "tdms", "wav"} or None
        ``"mcap"`` when it starts with the MCAP magic ``\\x89MCAP0\\r\\n``; ``"csv"`` when its
        first line's first cell (after an optional UTF-8 byte-order mark, blanks stripped) is
        ``time_s``, as the contract's CSV header always begins; ``"mat"``, ``"tdms"`` from
        :data:`MAGIC_FORMATS`; ``"wav"`` for ``RIFF....WAVE``; None otherwise (delimited text
        is not told here: ``file_io`` takes text that is none of these for it).
    """
    head = bytes(head)
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    for magic, fmt in MAGIC_FORMATS:
        if head.startswith(magic):
            return fmt
    if head[:4] in (b"RIFF", b"RIFX", b"RF64") and head[8:12] == b"WAVE":
        return "wav"
    head = head.removeprefix(_BOM)
    ends = [i for i in (head.find(b","), head.find(b"\n"), head.find(b"\r")) if i >= 0]
    first_cell = head[:min(ends)] if ends else head
    return "csv" if first_cell.strip(b" \t") == b"time_s" else None


def check_format(format: str, where: str, formats: tuple[str, ...] | None = None) -> str:
    """``format`` if it is one of ``formats`` (default the written ones, ``"csv"``, ``"mcap"``).

    Raises
    ------
    RecordingError
        Any other value (the message lists them), with ``supply="format"``.
    """
    formats = tuple(EXTENSIONS.values()) if formats is None else formats
    if format not in formats:
        names = ", ".join(map(repr, formats[:-1])) + f" and {formats[-1]!r}"
        shown = repr(format) if len(repr(format)) <= 42 else repr(format)[:40] + "..."
        raise RecordingError(f"unknown recording format {shown}; the formats are {names}",
                             where, supply="format")
    return format


def format_of_extension(path: str | os.PathLike[str], *, reading: bool = False) -> str | None:
    """The format of a path's extension (any case): ``"csv"`` or ``"mcap"``, or when
    ``reading`` any of :data:`READ_EXTENSIONS`; None for any other."""
    return (READ_EXTENSIONS if reading else EXTENSIONS).get(Path(path).suffix.lower())


def extension_words(path: str | os.PathLike[str]) -> str:
    """The extension of ``path`` as messages quote it: ``'.h5'`` or ``no extension``."""
    ext = Path(path).suffix.lower()
    return f"'{ext}'" if ext else "no extension"


def io_error(exc: OSError, where: str | os.PathLike[str], doing: str) -> RecordingError:
    """A :class:`RecordingError` for an operating-system error on a recording file.

    Parameters
    ----------
    exc : OSError
        The error raised by ``open``, ``read`` or ``write``.
    where : str or path-like
        The recording file (or what messages call the file object).
    doing : str
        ``"read"`` or ``"write"``.
    """
    reason = exc.strerror or str(exc)
    if isinstance(exc, FileNotFoundError) and doing == "read":
        reason = "no such file"
    return RecordingError(f"cannot {doing} the file: {reason}", str(where))
