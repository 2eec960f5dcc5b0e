"""Read and write recordings in either format: named, taken from the extension, or sniffed.

The formats are the contract's (docs/contract.md, section "Recordings"): CSV (with an
``OUT.json`` side file beside a path) in :mod:`diagnostics.recordings.csv_format` and MCAP (JSON
channels, or ROS 2 ``sensor_msgs/msg/Imu`` on reading) in
:mod:`diagnostics.recordings.mcap_format`. Sources and targets are paths, bytes or binary file
objects (:mod:`diagnostics.recordings.sources`).

The format modules are imported on first use, after the source's first bytes have been read:
they load numba and the MCAP libraries (about 0.3 s), which a command that fails on a missing
file, or never touches a format, should not wait for.
"""

from __future__ import annotations

import importlib
import io
from typing import Any

from diagnostics.errors import RecordingError
from diagnostics.recordings._channels import ReadOptions
from diagnostics.recordings.formats import format_titles
from diagnostics.recordings.recording import Recording, is_contract_column
from diagnostics.recordings.sources import (
    EXTENSIONS,
    MCAP_MAGIC,
    READ_EXTENSIONS,
    READ_FORMATS,
    Source,
    Target,
    buffer_of,
    check_format,
    describe,
    extension_words,
    format_of_extension,
    head_of,
    is_bytes,
    is_path,
    sniff_format,
)
from diagnostics.recordings.text_format import looks_like_text

_FORMAT_NAMES = " or ".join(f"'{f}'" for f in EXTENSIONS.values())
_EXTENSION_NAMES = " or ".join(EXTENSIONS)
_READ_FORMAT_NAMES = ", ".join(f"'{f}'" for f in READ_FORMATS)
_READ_EXTENSION_NAMES = ", ".join(READ_EXTENSIONS)


def read_recording(source: Source, *, format: str | None = None, name: str | None = None,
                   topic: str | None = None, axis: str | None = None,
                   sample_rate_hz: float | None = None, channel: str | int | None = None,
                   tachometer_channel: str | int | None = None,
                   units: str | None = None) -> Recording:
    """Read a recording from a path, bytes or a binary file object, in any format read.

    Parameters
    ----------
    source : str, path-like, bytes, bytearray, memoryview or binary file object
        The recording file, its content, or a file object holding it (read from its current
        position).
    format : {"csv", "mcap", "mat", "tdms", "wav", "text"}, optional
        The format. Default: from a path's extension (``.csv``, ``.mcap``, ``.mat``, ``.tdms``,
        ``.wav``, ``.txt``/``.tsv``/``.dat``/``.asc``, any case), else sniffed from the first
        bytes (:func:`~diagnostics.recordings.sources.sniff_format`), else delimited text when
        they are text. A ``.csv`` (or sniffed CSV) whose header is not all contract columns, or
        read with ``channel``, ``tachometer_channel``, ``units`` or ``sample_rate_hz``, is read
        as delimited text (:mod:`~diagnostics.recordings.text_format`).
    name : str, optional
        What error messages and :attr:`Recording.source` call a source that is not a path (an
        upload's file name; default: a file object's ``name``, else ``"<bytes>"``).
    topic : str, optional
        MCAP only: the channel to read (default ``/accel``, or the first ROS 2 Imu channel).
    axis : {"x", "y", "z"}, optional
        MCAP ROS 2 Imu only: the ``linear_acceleration`` component (default ``"z"``).
    sample_rate_hz : float, optional
        MAT, TDMS, text: the rate, Hz, when the file stores neither a rate nor a time channel
        (checked against it when it does).
    channel, tachometer_channel : str or int, optional
        MAT, TDMS, WAV, text: the acceleration and the tachometer (V) channel, by variable,
        ``group/channel`` or column name, or 0-based index among the candidates.
    units : str, optional
        MAT, TDMS, WAV, text: the acceleration's units (``m/s^2``, ``g``, ``mm/s^2`` ...;
        :data:`~diagnostics.recordings._channels.UNITS`), default m/s^2.

    Returns
    -------
    Recording

    Raises
    ------
    RecordingError
        An unknown ``format``, content whose format cannot be told (``supply="format"``),
        ``topic``/``axis`` given for a file that is not MCAP, the acquisition options given for
        an MCAP file, a file that cannot be read, or anything the format reader rejects
        (``supply="channel"``, ``"sample_rate_hz"``, ``"units"`` ... when an option would fix it).
    """
    fmt, source, where, options = resolve_format(source, format, name, topic, axis,
                                                 ReadOptions(sample_rate_hz, channel,
                                                             tachometer_channel, units))
    label = name if is_path(source) else where
    if fmt == "csv":
        from diagnostics.recordings.csv_format import read_csv

        return read_csv(source, name=label)
    if fmt == "mcap":
        from diagnostics.recordings.mcap_format import read_mcap

        return read_mcap(source, name=label, topic=topic, axis=axis)
    module = importlib.import_module(f"diagnostics.recordings.{fmt}_format")
    reader = getattr(module, f"read_{fmt}")
    return reader(source, name=label, options=options)


def resolve_format(source: Source, format: str | None, name: str | None, topic: str | None,
                   axis: str | None,
                   options: ReadOptions) -> tuple[str, Source, str, ReadOptions]:
    """The format a source is read in, as :func:`read_recording` decides it.

    Returns
    -------
    fmt, source, where, options
        The format (``"csv"`` only for a contract header read without acquisition options),
        the source (a pipe or socket read into bytes), what messages call it, the options.

    Raises
    ------
    RecordingError
        As :func:`read_recording`, for everything decided before a format reader runs (a
        missing or unreadable file included).
    """
    where = describe(source, name)
    if not (is_path(source) or is_bytes(source) or _seekable(source)):
        # A pipe or a socket: read it once, then sniff and parse the bytes.
        source = buffer_of(source, where)  # type: ignore[arg-type]
    if format is not None:
        fmt = check_format(format, where, READ_FORMATS)
    elif is_path(source) and format_of_extension(source, reading=True) is not None:  # type: ignore[arg-type]
        fmt = format_of_extension(source, reading=True)  # type: ignore[arg-type]
    else:
        fmt = _sniffed_format(source, where)
    if fmt != "mcap" and (topic is not None or axis is not None):
        raise RecordingError(f"topic and axis select an MCAP channel; a {fmt.upper()} file's "
                             "channel is chosen with channel", where, supply="channel")
    if format is None and fmt == "csv" and (options.given() or not _contract_header(source, where)):
        fmt = "text"
    if fmt in ("csv", "mcap") and options.given():
        raise RecordingError(f"{', '.join(options.given())} apply to MAT, TDMS, WAV and text "
                             f"files; a {fmt.upper()} recording states its rate, channels and "
                             "units (m/s^2)", where)
    if is_path(source):
        # A missing or unreadable file is reported before a format module loads numba (the
        # message is the one the format reader would give).
        head_of(source, where)
    return fmt, source, where, options


def write_recording(recording: Recording, target: Target, *, format: str | None = None,
                    name: str | None = None) -> None:
    """Write a recording to a path (atomically) or a binary file object, in either format.

    Parameters
    ----------
    recording : Recording
    target : str, path-like or binary file object
        ``OUT.csv`` (a path also gets the ``OUT.json`` side file) or ``OUT.mcap``, or an open
        binary file object (written from its current position, not closed; a CSV gets no side
        file).
    format : {"csv", "mcap"}, optional
        Required for a file object; for a path it overrides the extension.
    name : str, optional
        What error messages call a file object (default: its ``name``).

    Raises
    ------
    RecordingError
        Unknown extension or format, no format for a file object (``supply="format"``), a
        record the format cannot hold, or a file that cannot be written.
    TypeError
        ``target`` is bytes (use :func:`recording_to_bytes`) or not a file object.
    """
    if is_bytes(target):
        raise TypeError("write_recording writes to a path or a binary file object; "
                        "recording_to_bytes returns the file's bytes")
    where = describe(target, name)
    if format is not None:
        fmt = check_format(format, where)
    elif is_path(target):
        fmt = format_of_extension(target)  # type: ignore[arg-type]
        if fmt is None:
            raise RecordingError(f"cannot tell the recording format from "
                                 f"{extension_words(target)}; use a file ending in "
                                 f"{_EXTENSION_NAMES}", where, supply="format")
    else:
        raise RecordingError(f"name the format ({_FORMAT_NAMES}) to write a recording to a "
                             "file object", where, supply="format")
    if fmt == "csv":
        from diagnostics.recordings.csv_format import write_csv

        write_csv(recording, target, name=name)
    else:
        from diagnostics.recordings.mcap_format import write_mcap

        write_mcap(recording, target, name=name)


def recording_to_bytes(recording: Recording, format: str) -> bytes:
    """The content of the file :func:`write_recording` would write, as bytes.

    Parameters
    ----------
    recording : Recording
    format : {"csv", "mcap"}
        A CSV's bytes are the CSV text alone: the scenario and ground truth, which a path's
        side file would hold, are not in them (MCAP keeps them in its metadata).

    Returns
    -------
    bytes
    """
    buffer = io.BytesIO()
    write_recording(recording, buffer, format=format, name="<bytes>")
    return buffer.getvalue()


def _contract_header(source: Source, where: str) -> bool:
    """Whether the first line's cells (of the first :data:`SNIFF_BYTES`) are all contract CSV
    columns, so that the contract's CSV reader, with its stricter checks, reads the file."""
    head = head_of(source, where).removeprefix(b"\xef\xbb\xbf")
    line = head.split(b"\n")[0].split(b"\r")[0]
    complete = len(line) < len(head)
    cells = line.decode("ascii", "replace").split(",")
    if not complete:
        cells = cells[:-1]  # the last cell may be cut at SNIFF_BYTES
    return all(is_contract_column(c.strip(" \t")) for c in cells)


def _seekable(fh: Any) -> bool:
    try:
        return bool(fh.seekable())
    except (AttributeError, OSError):
        return False


def _sniffed_format(source: Source, where: str) -> str:
    """The format of a source whose name does not tell, sniffed from its first bytes."""
    head = head_of(source, where)
    fmt = sniff_format(head)
    if fmt is not None:
        return fmt
    if not head:
        raise RecordingError(f"the file is empty; expected a recording ({format_titles()})",
                             where)
    if looks_like_text(head):
        return "text"
    content = (f"it starts with neither the MCAP magic bytes ({MCAP_MAGIC!r}) nor a CSV header "
               "whose first cell is time_s, nor a MAT, TDMS or WAV header, and is not text")
    if is_path(source):
        raise RecordingError(f"cannot tell the recording format from "
                             f"{extension_words(source)} (not {_READ_EXTENSION_NAMES}), and "
                             f"{content}; use a file ending in {_READ_EXTENSION_NAMES}", where,
                             supply="format")
    raise RecordingError(f"cannot tell the recording format: {content}; name the format "
                         f"({_READ_FORMAT_NAMES})", where, supply="format")
