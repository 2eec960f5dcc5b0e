"""Reading a recording of any length as consecutive pieces, in memory bounded by the piece.

:func:`read_segments` yields the record :func:`~diagnostics.recordings.file_io.read_recording`
would return, cut into consecutive :class:`~diagnostics.recordings.recording.Recording` pieces
of at most ``max_samples`` samples, reading the file as it goes: a 10-minute, 30-million-sample
record can be analysed piece by piece in the memory of one piece. The pieces, concatenated, are
the whole read's samples exactly; each piece carries the whole record's sample rate, format,
source, scenario and ground truth, and ``start_time_s`` = the time of its first sample. The
checks the whole read makes over the file (a uniform time step, one sample rate, finite
samples, contiguous batches) are made piece by piece, across piece boundaries too, with the
same messages; a fault is raised when the iteration reaches it, after the pieces before it.

Memory, per format (docs/recordings.md, "Long records"): CSV, MCAP, text, WAV, MAT v7.3 and
TDMS files given by path are read in bounded blocks, so a reader holds about one piece plus a
fixed few MB; MAT v5 files are read whole by scipy (their bound is the file's size, or for compressed
variables the decoded bound of :mod:`diagnostics.recordings._limits`), as are
bytes and file objects (already in memory, or read whole first).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from dataclasses import dataclass

from diagnostics.recordings._channels import ReadOptions
from diagnostics.recordings._pieces import check_piece_size, sliced
from diagnostics.recordings.file_io import read_recording, resolve_format
from diagnostics.recordings.recording import Recording
from diagnostics.recordings.sources import Source, describe, is_path


def read_segments(source: Source, *, max_samples: int, format: str | None = None,
                  name: str | None = None, topic: str | None = None, axis: str | None = None,
                  sample_rate_hz: float | None = None, channel: str | int | None = None,
                  tachometer_channel: str | int | None = None,
                  units: str | None = None) -> Iterator[Recording]:
    """The recording of a file as consecutive pieces of at most ``max_samples`` samples.

    Parameters
    ----------
    source : str, path-like, bytes, bytearray, memoryview or binary file object
        As for :func:`~diagnostics.recordings.file_io.read_recording`; only a path is read in
        bounded memory (bytes are in memory already, a file object is read whole).
    max_samples : int
        Samples per piece, at least 3. Every piece has ``max_samples`` samples except the last
        (shorter), or the last two when one sample would remain: ``max_samples - 1`` and 2 (a
        record has at least 2 samples).
    format, name, topic, axis, sample_rate_hz, channel, tachometer_channel, units
        As for :func:`~diagnostics.recordings.file_io.read_recording`.

    Returns
    -------
    iterator of Recording
        The pieces in time order. Piece ``k`` starting at sample ``i`` has ``start_time_s`` =
        the whole record's ``start_time_s + i / sample_rate_hz``.

    Raises
    ------
    RecordingError
        What :func:`~diagnostics.recordings.file_io.read_recording` raises, with the same
        message: an unknown format, a missing file or ``max_samples`` below 3 (``supply=
        "max_samples"``) when called; a fault in the file when the iteration reaches it (the
        header, options and side file before the first piece).

    Notes
    -----
    Memory: about ``max_samples`` x channels x 8 bytes for the piece being built plus the one
    the caller holds, and a fixed few MB of file blocks (CSV and text 4 MiB blocks, MCAP one
    chunk, WAV, MAT v7.3 and TDMS one piece read at its offset), independent of the file's length.
    MAT v5 files are read whole (scipy cannot read part of one): there the bound is the file,
    or for compressed variables the decoded bound of :mod:`diagnostics.recordings._limits`.
    """
    options = ReadOptions(sample_rate_hz, channel, tachometer_channel, units)
    where = describe(source, name)
    size = check_piece_size(max_samples, where)
    fmt, source, where, options = resolve_format(source, format, name, topic, axis, options)
    label = name if is_path(source) else where
    if fmt == "csv":
        from diagnostics.recordings.csv_format import iter_csv_segments

        return iter_csv_segments(source, size, name=label)
    if fmt == "mcap":
        from diagnostics.recordings.mcap_format import iter_mcap_segments

        return iter_mcap_segments(source, size, name=label, topic=topic, axis=axis)
    module = importlib.import_module(f"diagnostics.recordings.{fmt}_format")
    reader = getattr(module, f"iter_{fmt}_segments", None)
    if reader is None:
        return _whole_then_sliced(source, size, fmt, label, topic, axis, options)
    return reader(source, size, name=label, options=options)


def _whole_then_sliced(source: Source, max_samples: int, fmt: str, label: str | None,
                       topic: str | None, axis: str | None,
                       options: ReadOptions) -> Iterator[Recording]:
    """The pieces of a whole read (formats without a block reader, and in-memory sources)."""
    record = read_recording(source, format=fmt, name=label, topic=topic, axis=axis,
                            sample_rate_hz=options.sample_rate_hz, channel=options.channel,
                            tachometer_channel=options.tachometer_channel, units=options.units)
    yield from sliced(record, max_samples)


@dataclass(frozen=True)
class RecordLength:
    """How long a record is, found without reading its samples.

    Parameters
    ----------
    n_samples : int
        Samples per channel (an estimate when ``exact`` is False).
    sample_rate_hz : float or None
        The rate, Hz, when the file (or the ``sample_rate_hz`` given) says it without reading
        the samples; None otherwise (a text file's time column).
    exact : bool
        Whether ``n_samples`` is the count :func:`read_recording` would give (for a valid
        file): True for CSV (its row count), WAV, MAT, TDMS and ROS 2 Imu; False for MCAP JSON
        channels (messages x the first batch's samples) and delimited text (file size / mean
        line length of its first lines).
    """

    n_samples: int
    sample_rate_hz: float | None
    exact: bool

    @property
    def duration_s(self) -> float | None:
        """``n_samples / sample_rate_hz``, s, or None without a rate."""
        return None if self.sample_rate_hz is None else self.n_samples / self.sample_rate_hz


def recording_length(source: Source, *, format: str | None = None, name: str | None = None,
                     topic: str | None = None, axis: str | None = None,
                     sample_rate_hz: float | None = None, channel: str | int | None = None,
                     tachometer_channel: str | int | None = None,
                     units: str | None = None) -> RecordLength:
    """The length of a recording from its metadata (or a fast count), to decide whether to
    read it whole or with :func:`read_segments`.

    Parameters
    ----------
    source, format, name, topic, axis, sample_rate_hz, channel, tachometer_channel, units
        As for :func:`~diagnostics.recordings.file_io.read_recording`.

    Returns
    -------
    RecordLength

    Raises
    ------
    RecordingError
        What the format's reader raises before reading samples (unknown format, a missing
        file, an unknown channel, a damaged header ...).

    Notes
    -----
    Cost: a CSV is surveyed (one pass of line counting in 4 MiB blocks: 4 s for 952 MB), an
    MCAP file's summary and first message are read, a WAV, MAT or TDMS file's headers; a text
    file's first 64 KiB. Memory is bounded in each case but for MAT v5 files, bytes and file
    objects, which are read whole.
    """
    options = ReadOptions(sample_rate_hz, channel, tachometer_channel, units)
    fmt, source, where, options = resolve_format(source, format, name, topic, axis, options)
    label = name if is_path(source) else where
    if fmt == "csv":
        from diagnostics.recordings.csv_format import csv_reader

        with csv_reader(source, label) as reader:
            return RecordLength(reader.n_rows, None if reader.step is None else reader.rate,
                                True)
    if fmt == "mcap":
        from diagnostics.recordings.mcap_format import mcap_length

        return RecordLength(*mcap_length(source, name=label, topic=topic, axis=axis))
    if fmt == "text":
        from diagnostics.recordings.text_format import text_length

        return RecordLength(*text_length(source, name=label, options=options))
    # WAV, MAT, TDMS: the block reader's metadata, or the pieces of a whole read.
    module = importlib.import_module(f"diagnostics.recordings.{fmt}_format")
    items = getattr(module, f"iter_{fmt}_segments")(source, 1 << 20, name=label,
                                                     options=options, length_only=True)
    n = 0
    rate = None
    for item in items:
        if isinstance(item, tuple):
            return RecordLength(item[0], item[1], True)
        n += item.n_samples
        rate = item.sample_rate_hz
    return RecordLength(n, rate, True)
