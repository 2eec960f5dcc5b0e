"""Bounds on what a file may make a reader decode: inflated bytes, declared sizes, object counts.

A compressed unit (an MCAP chunk, a MATLAB v5 ``miCOMPRESSED`` element, an HDF5 chunk) can
inflate thousands of times: 100 kB of zstd hold 3 GiB of zeros. Every reader therefore checks
what a file may decode against :func:`decoded_bound` of its size *before* it inflates anything
(the sizes the file declares) and *while* it inflates (:func:`inflated_size` streams the unit
in blocks of :data:`BLOCK` bytes and stops at the bound), so that neither a declared size nor a
lying one costs more than the bound. The bound is

    ``max(max_inflation_ratio x file size, max_segment_samples x 8 bytes)``

(:class:`~diagnostics.settings.DiagnosisSettings`): 16 times the file, or one segment of float64
samples (64 MiB) for a small file, which is what the service can use of a record anyway (it
diagnoses records in segments). Object counts (channels, segments, listings) are bounded with
:func:`check_count`. Every refusal is a :class:`~diagnostics.errors.RecordingError` naming the
file, the unit, the count or size and the bound.
"""

from __future__ import annotations

import io
import zlib
from typing import Any

from diagnostics.errors import RecordingError
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings

#: Bytes inflated per step while a unit is measured: the memory the measuring costs.
BLOCK = 1 << 20
#: Bytes per float64 sample, of the segment the bound allows a small file.
_SAMPLE_BYTES = 8


def decoded_bound(file_size: int, settings: DiagnosisSettings = DEFAULT_SETTINGS) -> int:
    """The most bytes a file of ``file_size`` bytes may decode to, in all (module docstring)."""
    return int(max(settings.max_inflation_ratio * file_size,
                   settings.max_segment_samples * _SAMPLE_BYTES))


def too_large(what: str, size: int | str, bound: int, file_size: int,
              where: str) -> RecordingError:
    """The refusal of a unit (or a declared shape) that decodes to more than ``bound``."""
    return RecordingError(f"{what} decodes to {size} bytes, more than this reader inflates from "
                          f"a file of {file_size} bytes ({bound} bytes: "
                          f"{DEFAULT_SETTINGS.max_inflation_ratio:g} times the file, at least "
                          "one segment of float64 samples); the file is corrupt or a "
                          "decompression bomb: send the record uncompressed or in several files",
                          where)


def check_count(count: int, bound: int, what: str, where: str) -> None:
    """Refuse a file that declares more than ``bound`` of ``what`` (``channels``, ...)."""
    if count > bound:
        raise RecordingError(f"the file declares {count} {what}, more than this reader takes "
                             f"({bound}); an acquisition has tens of channels: the file is "
                             "corrupt or not a recording", where)


def inflated_size(compression: str, data: Any, cap: int) -> int:
    """Bytes ``data`` inflates to, counted in blocks of :data:`BLOCK`, at most ``cap + 1``.

    Parameters
    ----------
    compression : {"zstd", "lz4", "zlib", ""}
        The unit's compression (``""``: stored as it is; every frame of a zstd or lz4 unit is
        counted).
    data : bytes-like
        The compressed unit.
    cap : int
        Counting stops past this many bytes (the result is then ``> cap``): the memory is one
        block whatever the unit holds.

    Raises
    ------
    ValueError, zstandard.ZstdError, RuntimeError
        Damaged compressed data (the caller reports the file as corrupt).
    """
    if compression == "":
        return len(data)
    if compression == "zstd":
        return _zstd_size(data, cap)
    if compression == "lz4":
        return _lz4_size(data, cap)
    if compression == "zlib":
        return _zlib_size(data, cap)
    raise ValueError(f"unknown compression {compression!r}")


def _zstd_size(data: Any, cap: int) -> int:
    import zstandard

    reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data), read_across_frames=True)
    total = 0
    with reader:
        while total <= cap:
            block = reader.read(BLOCK)
            if not block:
                break
            total += len(block)
    return total


def _lz4_size(data: Any, cap: int) -> int:
    import lz4.frame

    total = 0
    rest = bytes(data)
    while rest and total <= cap:
        inflater = lz4.frame.LZ4FrameDecompressor()
        block = inflater.decompress(rest, max_length=BLOCK)
        total += len(block)
        while not inflater.eof and total <= cap:
            if inflater.needs_input:  # the frame ends before its end mark: truncated
                raise ValueError("lz4 frame is truncated")
            block = inflater.decompress(b"", max_length=BLOCK)
            total += len(block)
        rest = inflater.unused_data if inflater.eof else b""
    return total


def _zlib_size(data: Any, cap: int) -> int:
    inflater = zlib.decompressobj()
    total = 0
    pending = bytes(data)
    while total <= cap:
        block = inflater.decompress(pending, BLOCK)
        total += len(block)
        pending = inflater.unconsumed_tail
        if not block and not pending:
            break
        if inflater.eof:
            break
    return total


def source_size(source: Any) -> int:
    """Bytes of a path's file, or of a seekable file object from its start (position kept)."""
    import os

    if isinstance(source, str | os.PathLike):
        return os.stat(source).st_size
    here = source.tell()
    try:
        return source.seek(0, io.SEEK_END)
    finally:
        source.seek(here)
