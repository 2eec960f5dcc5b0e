"""TDMS recordings (National Instruments LabVIEW/DAQmx) through ``npTDMS``.

A TDMS file holds groups of channels; each channel of at least 2 numeric samples is a
candidate, named ``group/channel`` (or chosen by 0-based index in file order). The rate comes
from the channel's ``wf_increment`` property (the waveform's sample period, s), as DAQmx writes
it; otherwise ``sample_rate_hz`` must be given.
"""

from __future__ import annotations

import contextlib
import logging
import struct
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np

from diagnostics.errors import RecordingError
from diagnostics.recordings._channels import (
    ReadOptions,
    agree_rate,
    as_file,
    build,
    build_pieces,
    choose,
    library_error,
    quoted,
)
from diagnostics.recordings._limits import check_count, source_size
from diagnostics.recordings._pieces import sliced
from diagnostics.recordings.recording import Recording
from diagnostics.recordings.sources import Source, describe, head_of, is_path
from diagnostics.settings import DEFAULT_SETTINGS

#: The lead-in tag every TDMS segment starts with (NI, "TDMS File Format Internal Structure").
TDMS_MAGIC = b"TDSm"


def read_tdms(source: Source, *, name: str | None = None,
              options: ReadOptions | None = None) -> Recording:
    """Read a recording from a TDMS file.

    Parameters
    ----------
    source : path, bytes or binary file object
    name : str, optional
        What messages call a source that is not a path.
    options : ReadOptions, optional
        ``channel`` is ``"group/channel"`` or a 0-based index among the candidates.

    Raises
    ------
    RecordingError
        Not TDMS, truncated or corrupt, no or several candidates without a choice (listed), an
        unknown channel, NaN or infinite samples, no sample rate, text in a numeric channel.
    """
    from nptdms import TdmsFile

    options = options or ReadOptions()
    where = describe(source, name)
    label = None if is_path(source) else where
    fh = as_file(source, where)
    head = head_of(fh, where)
    _check_magic(head, where)
    _check_segments(fh, where)
    try:
        with _library_warnings() as warned:
            tdms = TdmsFile.read(fh)
        _refuse_truncated(warned, where)
        found = {f"{g.name}/{c.name}": c for g in tdms.groups() for c in g.channels()}
        channels: dict[str, np.ndarray] = {}
        for key, channel in found.items():
            data = channel[:]
            if np.issubdtype(np.asarray(data).dtype, np.number) and len(data) >= 2:
                channels[key] = np.asarray(data)
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001 - npTDMS raises many types on a corrupt file
        raise library_error(exc, where, "TDMS") from None
    sizes = {k: v.size for k, v in channels.items()}
    accel = choose(sizes, options.channel, "channel", "channel", where)
    rate = _increment_rate(found, accel, options, where)
    return build(where, "tdms", rate, channels, options, what="channel", label=label)


def _check_magic(head: bytes, where: str) -> None:
    if not head.startswith(TDMS_MAGIC):
        raise RecordingError(f"not a TDMS file: it starts with {quoted(head[:8])}, not "
                             f"{TDMS_MAGIC!r}", where)


#: A segment's lead-in: tag, table-of-contents mask, version, next segment offset, raw data
#: offset (NI, "TDMS File Format Internal Structure"; always little-endian).
_LEAD_IN = struct.Struct("<4sIIQQ")
_TOC_METADATA, _TOC_BIG_ENDIAN = 1 << 1, 1 << 6


def _check_segments(source: Any, where: str) -> None:
    """Refuse a file that lists more objects than npTDMS should be asked to index, before it
    reads any metadata (it keeps about 2 kB per object listing: 1.5 M channels without data
    took 50 s and 3.7 GB).

    The segments are walked by their lead-ins (28 bytes each) and each metadata's object count
    (the 4 bytes after the lead-in) is read: at most ``max_file_objects`` per segment, and
    segments and listings together at most ``max_object_listings``. A damaged lead-in ends the
    walk; npTDMS names the damage.
    """
    settings = DEFAULT_SETTINGS
    size = source_size(source)
    with (open(source, "rb") if is_path(source) else contextlib.nullcontext(source)) as fh:
        here = None if is_path(source) else fh.tell()
        pos, segments, listings = 0, 0, 0
        try:
            while pos + _LEAD_IN.size <= size:
                fh.seek(pos)
                tag, toc, _, next_offset, _ = _LEAD_IN.unpack(fh.read(_LEAD_IN.size))
                if tag != TDMS_MAGIC:
                    break
                segments += 1
                check_count(segments, settings.max_object_listings, "segments", where)
                if toc & _TOC_METADATA and pos + _LEAD_IN.size + 4 <= size:
                    order = ">" if toc & _TOC_BIG_ENDIAN else "<"
                    (objects,) = struct.unpack(order + "I", fh.read(4))
                    check_count(objects, settings.max_file_objects,
                                f"objects in segment {segments}", where)
                    listings += objects
                    check_count(listings, settings.max_object_listings,
                                "object listings (all segments)", where)
                if next_offset == 0xFFFFFFFFFFFFFFFF:
                    break  # the last segment, never finished by its writer
                pos += _LEAD_IN.size + next_offset
        finally:
            if here is not None:
                fh.seek(here)


def _refuse_truncated(warned: list[str], where: str) -> None:
    """npTDMS reads what it can of a file cut short and only logs it: a record missing its end
    is refused, not diagnosed as if it were whole."""
    if warned:
        raise RecordingError(f"not a readable TDMS file (truncated?): {warned[0][:80]}", where)


def _increment_rate(found: dict[str, Any], accel: str | None, options: ReadOptions,
                    where: str) -> float | None:
    """The rate the acceleration channel's ``wf_increment`` (s) gives, or None."""
    if accel is None:
        return None
    increment = found[accel].properties.get("wf_increment")
    if increment is None:
        return None
    step = float(increment)
    if not (np.isfinite(step) and step > 0):
        raise RecordingError(f"channel {quoted(accel)} has wf_increment {step!r}; a "
                             "sample period must be a positive number of seconds", where,
                             supply="sample_rate_hz")
    return agree_rate(1.0 / step, options, where, f"wf_increment of {quoted(accel)}")


def iter_tdms_segments(source: Source, max_samples: int, *, name: str | None = None,
                       options: ReadOptions | None = None,
                       length_only: bool = False) -> Iterator[Recording | tuple[int, float]]:
    """Consecutive pieces of a TDMS recording (:func:`read_tdms`'s checks and messages).

    A path is opened with :meth:`nptdms.TdmsFile.open`, which reads the segments' metadata
    only; each piece's samples are read with ``channel.read_data(offset, length)``. Bytes and
    file objects are read whole and cut. With ``length_only`` the one item (a path) is
    (samples, rate) of the chosen channels, from the segments' metadata.
    """
    from nptdms import TdmsFile

    options = options or ReadOptions()
    where = describe(source, name)
    if not is_path(source):
        yield from sliced(read_tdms(source, name=name, options=options), max_samples)
        return
    head = head_of(source, where)
    _check_magic(head, where)
    _check_segments(source, where)
    try:
        with _library_warnings() as warned:
            tdms = TdmsFile.open(source)
        if warned:
            tdms.close()
            _refuse_truncated(warned, where)
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001 - as in read_tdms
        raise library_error(exc, where, "TDMS") from None
    with tdms:
        found = {f"{g.name}/{c.name}": c for g in tdms.groups() for c in g.channels()}
        sizes = {key: len(c) for key, c in found.items()
                 if c.dtype is not None and np.issubdtype(c.dtype, np.number) and len(c) >= 2}
        accel = choose(sizes, options.channel, "channel", "channel", where)
        rate = _increment_rate(found, accel, options, where)

        def load(key: str, first: int, stop: int) -> np.ndarray:
            try:
                with _library_warnings() as short:
                    data = np.asarray(found[key].read_data(first, stop - first))
            except Exception as exc:  # noqa: BLE001
                raise library_error(exc, where, "TDMS") from None
            if short or data.size != stop - first:
                raise RecordingError("not a readable TDMS file (truncated?): channel "
                                     f"{quoted(key)} holds {data.size} of the samples "
                                     f"{first}..{stop - 1}", where)
            return data

        yield from build_pieces(where, "tdms", rate, sizes, load, options, max_samples,
                                what="channel", length_only=length_only)


class _Collect(logging.Handler):
    """Keeps the messages npTDMS logs at WARNING or above in this thread (another thread's
    read is not this file's problem)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.thread = threading.get_ident()
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.thread == self.thread:
            self.messages.append(record.getMessage())


@contextlib.contextmanager
def _library_warnings() -> Iterator[list[str]]:
    """The warnings npTDMS logs while the block runs (incomplete metadata, short data)."""
    logger = logging.getLogger("nptdms")
    handler = _Collect()
    logger.addHandler(handler)
    try:
        yield handler.messages
    finally:
        logger.removeHandler(handler)
