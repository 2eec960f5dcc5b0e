"""MCAP recordings (contract, section "Recordings"): JSON sample channels; ROS 2 Imu on reading.

File layout (what :func:`write_mcap` writes)
--------------------------------------------
* Channels with schema encoding ``jsonschema`` (schema :data:`SCHEMA_NAME`) and message encoding
  ``json``: ``/accel`` (m/s^2), ``/tachometer`` (V) when the record has one, and
  ``/mesh_force/sp1`` ... ``/mesh_force/spN``, ``/mesh_force/rp1`` ... ``/mesh_force/rpN`` (N)
  when it has mesh forces. Channel metadata give the ``unit`` and the CSV ``column`` name.
* Samples batched :data:`BATCH_S` = 0.1 s per message, each message::

      {"timestamp":{"sec":S,"nsec":N},"sample_rate_hz":R,"samples":[v0,v1,...]}

  with the first sample's time in ``timestamp`` and as ``log_time`` = ``publish_time`` (ns).
* zstd-compressed chunks, message indexes and a summary, laid out as the ``mcap`` library's
  :class:`mcap.writer.Writer` lays them out (:mod:`diagnostics.recordings._mcap_writer`).
* A metadata record ``scenario`` whose map holds the scenario JSON under ``json`` and the ground
  truth JSON under ``ground_truth``; a metadata record ``sidebands`` with the format version and
  the sample precision.

Precision. Samples are stored with float32 precision: each value x is printed as
``f = float32(x)`` with 8 significant digits when the nearest 8-digit decimal reads back as
``f`` (checked for 1e-15 <= |f| <= 9.007e37), else with 9, which always do; integer values
below 1e9 are printed as integers. A reader gets that decimal, within 2**-23 (1.2e-7) of x
relative (half a float32 step from rounding to float32, at most half a step more from the
decimal), and exactly ``float32(x)`` after casting to float32. A 24-bit data acquisition system
resolves 2**-23 of its full scale, no finer, so nothing measured is lost; simulated records lose
digits no transducer could have delivered. Times are exact to 1 ns.

Speed. Python's ``json`` module formats and parses a few MB/s of numbers, far too slow for
3 million samples a minute. Only the sample text is done by hand, because no library does it
fast: a numba kernel (:func:`diagnostics.recordings._decimal_text.format_batch_messages`)
prints each batch's JSON text into a byte buffer, formatting the next block of batches in a
worker thread while the previous one is compressed; a numba kernel
(:func:`diagnostics.recordings._decimal_text.parse_batch_message`) parses messages of the shape
above (keys in any order, any JSON whitespace) with an exact decimal parser (Clinger's fast
path [3]_), in a worker thread while the ``mcap`` reader decompresses the next messages. Any
message it does not recognise (other keys, escapes, more than 18 digits, exponents beyond the
fast path, ``NaN``) is handed to ``json.loads``, so files from other writers read too, only
slower. Everything else, the MCAP records, indexes, reading, decompression and ROS 2 CDR
decoding, is the ``mcap`` and ``mcap-ros2-support`` libraries' work.

Compression. Chunks are compressed with :data:`ZSTD_PARAMETERS` (zstd's fast strategy) and a
content checksum: on sample text zstd's default level 3, which ``mcap.writer.Writer`` hard-codes,
is 2-3 times slower and compresses *worse*. The checksum (xxhash64, verified by every zstd
decoder) replaces MCAP's optional chunk CRC-32, one more pass over all the text (about 10 ms per
40 MB, 1/8 of the compression time).

Bounds. Before the ``mcap`` library reads a file, :func:`_check_records` walks its top-level
records: every chunk's declared and real uncompressed size (inflated in blocks, never whole)
against ``max_mcap_chunk_bytes`` and, together, the decoded bound of the file's size
(:mod:`diagnostics.recordings._limits`); channel, schema and metadata counts and sizes. Scenario
metadata and JSON messages are parsed with bounded depth and digits
(:mod:`diagnostics.bounded_parse`).

Sources. :func:`read_mcap` takes a path, the file's bytes or a binary file object;
:func:`write_mcap` a path (written atomically) or a binary file object (any stream: offsets are
counted, not asked of it). Error messages are the same for each; only their ``where`` differs.

References
----------
.. [1] MCAP file format specification, https://mcap.dev/spec (records, chunks, summary).
.. [2] Foxglove well-known encodings: ``jsonschema`` schema / ``json`` message encoding, and the
   ``{sec, nsec}`` time object, https://mcap.dev/spec/registry.
.. [3] W. D. Clinger, "How to read floating point numbers accurately", PLDI 1990, 92-101.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import struct
from collections.abc import Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, BinaryIO

import numpy as np
import zstandard
from mcap.reader import make_reader
from mcap.records import Channel, Schema

from diagnostics.bounded_parse import loads_json
from diagnostics.errors import InputError, RecordingError
from diagnostics.recordings._channels import LISTED, QUOTE_CHARS, quoted
from diagnostics.recordings._decimal_text import format_batch_messages, parse_batch_message
from diagnostics.recordings._limits import check_count, decoded_bound, inflated_size, too_large
from diagnostics.recordings._mcap_writer import Compress, McapWriter
from diagnostics.recordings._pieces import PieceCutter, sliced
from diagnostics.recordings.atomic import atomic_files
from diagnostics.recordings.recording import Recording, is_mesh_key, mesh_key_order
from diagnostics.recordings.ros2_imu import (
    AXES,
    DEFAULT_AXIS,
    IMU_TYPES,
    decoder_factory,
    imu_recording,
    is_imu,
)
from diagnostics.recordings.sources import (
    MCAP_MAGIC,
    Source,
    Target,
    buffer_of,
    describe,
    io_error,
    is_bytes,
    is_path,
)
from diagnostics.settings import DEFAULT_SETTINGS

#: Samples per message, in seconds of record (contract: "about 0.1 s per message").
BATCH_S = 0.1
TOPIC_ACCEL = "/accel"
TOPIC_TACHOMETER = "/tachometer"
MESH_FORCE_PREFIX = "/mesh_force/"
SCHEMA_NAME = "sidebands.SampleBatch"
#: Format version written in the ``sidebands`` metadata record.
FORMAT_VERSION = "1"
#: Default uncompressed chunk size, bytes: large enough that per-chunk overhead vanishes, small
#: enough that a reader holds little at a time and a time window reads few chunks.
CHUNK_SIZE = 4 * 1024 * 1024
#: zstd parameters for sample text: the fast strategy (that of level 1, with Huffman-coded
#: literals) with a 64 KiB window, a 256-entry hash table and a 7-byte minimum match. Noisy
#: digits are nearly all literals, which the entropy coder packs to ~3.5 bits; a bigger match
#: search finds little (level 1: 8 % smaller, 40 % slower; level 3: slower and larger).
ZSTD_PARAMETERS = zstandard.ZstdCompressionParameters(
    strategy=zstandard.STRATEGY_FAST, window_log=16, hash_log=8, chain_log=16, search_log=1,
    min_match=7, target_length=0, write_checksum=True, write_content_size=True)
#: Batches formatted per block when writing (one block formats while the previous compresses).
_BLOCK_BATCHES = 16
_MAX_SAMPLE_BYTES = 16  # "-1.23456789e-38,"
# float32 rounds values from max float32 + half a unit in its last place up to infinity.
_FLOAT32_OVERFLOW = float(np.finfo(np.float32).max) * (1 + 2.0**-25)
_MAX_HEADER_BYTES = 96
#: Messages handed to the parsing thread at a time when reading.
_PARSE_GROUP = 32

SCHEMA = {
    "title": SCHEMA_NAME,
    "description": "A batch of uniformly sampled values; timestamp is the first sample's time.",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
            },
            "required": ["sec", "nsec"],
        },
        "sample_rate_hz": {"type": "number", "exclusiveMinimum": 0},
        "samples": {"type": "array", "items": {"type": "number"}},
    },
    "required": ["timestamp", "sample_rate_hz", "samples"],
}

_UNITS = {"acceleration_m_s2": "m/s^2", "tachometer_v": "V"}
_MESH_TOPIC = re.compile(r"^/mesh_force/((?:sp|rp)[1-9][0-9]*)$")



# ---------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Stream:
    """One channel to write: topic, samples (float64, printed with float32 precision) and
    channel metadata."""

    topic: str
    values: np.ndarray
    metadata: dict[str, str]


def topics_of(recording: Recording) -> dict[str, str]:
    """MCAP topic of each channel (keyed by CSV column name), contract order."""
    out = {"acceleration_m_s2": TOPIC_ACCEL}
    if recording.tachometer_v is not None:
        out["tachometer_v"] = TOPIC_TACHOMETER
    out.update({f"mesh_force_{key}_n": MESH_FORCE_PREFIX + key for key in recording.mesh_forces_n})
    return out


def write_mcap(recording: Recording, target: Target, *, chunk_size: int = CHUNK_SIZE,
               compression: str = "zstd", name: str | None = None) -> None:
    """Write a recording as MCAP (contract, "Recordings"): atomically to a path, or into a binary
    file object.

    Parameters
    ----------
    recording : Recording
        ``start_time_s`` must be >= 0 (MCAP times are unsigned ns).
    target : str, path-like or binary file object
        A file object is written from its current position and not closed; it need not be
        seekable.
    chunk_size : int
        Uncompressed chunk size, bytes (default :data:`CHUNK_SIZE`).
    compression : {"zstd", "lz4", "none"}
        Chunk compression; ``"lz4"`` needs the ``lz4`` package.
    name : str, optional
        What error messages call a file object (default: its ``name``, else
        ``"<file object>"``).

    Raises
    ------
    RecordingError
        Negative start time, a sample beyond the float32 range (channel and index named), an
        unknown compression, or a file that cannot be written. For a path nothing is left behind
        on any failure, ``KeyboardInterrupt`` included.

    Notes
    -----
    Samples are stored with float32 precision; see the module docstring.
    """
    where = describe(target, name)
    compress = _compressor(compression, where)
    if recording.start_time_s < 0:
        raise RecordingError(f"start_time_s is {recording.start_time_s!r} s; MCAP log times are "
                             "unsigned nanoseconds, so a record must start at t >= 0", where)
    streams = _streams(recording, where)
    try:
        if is_path(target):
            with atomic_files(target) as (fh,):  # type: ignore[arg-type]
                _write_file(fh, recording, streams, compression, compress, chunk_size)
        else:
            _write_file(target, recording, streams, compression, compress,  # type: ignore[arg-type]
                        chunk_size)
    except OSError as exc:
        raise io_error(exc, where, "write") from None


def _compressor(compression: str, where: str) -> Compress | None:
    """The chunk compression function of ``compression`` (None for ``"none"``)."""
    if compression == "zstd":
        return zstandard.ZstdCompressor(compression_params=ZSTD_PARAMETERS).compress
    if compression == "lz4":
        try:
            import lz4.frame
        except ImportError:
            raise RecordingError("lz4 compression needs the lz4 package; use 'zstd' or install "
                                 "lz4", where) from None
        return lz4.frame.compress
    if compression == "none":
        return None
    raise RecordingError(f"unknown compression {compression!r}; use one of zstd, lz4, none",
                         where)


def _write_file(fh: BinaryIO, recording: Recording, streams: list[_Stream], compression: str,
                compress: Compress | None, chunk_size: int) -> None:
    """The whole MCAP file: header, metadata, schema and channels, the samples, the summary."""
    writer = McapWriter(fh, compression="" if compression == "none" else compression,
                        compress=compress, chunk_size=chunk_size,
                        crcs=compression != "zstd")  # zstd frames carry their own checksum
    writer.start(profile="", library="sidebands " + _version())
    _write_metadata(writer, recording)
    ids = _register(writer, streams)
    _write_samples(writer, recording, streams, ids)
    writer.finish()


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("sidebands")
    except Exception:  # noqa: BLE001 - not installed (running from a checkout)
        return "dev"


def _streams(recording: Recording, where: str) -> list[_Stream]:
    out = []
    for column, topic in topics_of(recording).items():
        values = recording.channels[column]
        # max/min scan without allocating: beyond this, float32 rounding gives infinity.
        if max(values.max(), -values.min()) >= _FLOAT32_OVERFLOW:
            i = int(np.argmax(np.abs(values) >= _FLOAT32_OVERFLOW))
            raise RecordingError(f"channel {column} sample {i} ({float(values[i])!r}) is beyond "
                                 "the float32 range (3.4e38) that MCAP samples are stored in",
                                 where)
        unit = _UNITS.get(column, "N")
        out.append(_Stream(topic, values, {"unit": unit, "column": column}))
    return out


def _write_metadata(writer: McapWriter, recording: Recording) -> None:
    writer.add_metadata("sidebands", {
        "format_version": FORMAT_VERSION,
        "sample_precision": "float32",
        "batch_s": repr(BATCH_S),
    })
    if recording.scenario is not None or recording.ground_truth is not None:
        writer.add_metadata("scenario", {
            "json": json.dumps(recording.scenario),
            "ground_truth": json.dumps(recording.ground_truth),
        })


def _register(writer: McapWriter, streams: list[_Stream]) -> list[int]:
    schema_id = writer.register_schema(SCHEMA_NAME, "jsonschema",
                                       json.dumps(SCHEMA, separators=(",", ":")).encode())
    return [writer.register_channel(s.topic, "json", schema_id, s.metadata) for s in streams]


def _batch_plan(recording: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Batch start indices (with n appended) and the first-sample time of each batch, ns."""
    n = recording.n_samples
    size = max(1, round(BATCH_S * recording.sample_rate_hz))
    starts = np.append(np.arange(0, n, size, dtype=np.int64), n)
    base_ns = round(recording.start_time_s * 1e9)
    offset_ns = np.rint(starts[:-1] * (1e9 / recording.sample_rate_hz)).astype(np.int64)
    return starts, base_ns + offset_ns


class _BlockFormatter:
    """Prints block k (:data:`_BLOCK_BATCHES` batches of every stream) into buffer k % 2.

    Two buffers let one block be formatted (in a worker thread) while the writer copies the
    messages of the previous one.
    """

    def __init__(self, streams: list[_Stream], starts: np.ndarray, time_ns: np.ndarray,
                 rate_hz: float) -> None:
        self.streams = streams
        self.starts = starts
        self.sec, self.nsec = np.divmod(time_ns, 1_000_000_000)
        self.n_batches = starts.size - 1
        self.firsts = range(0, self.n_batches, _BLOCK_BATCHES)
        self.rate_text = np.frombuffer(repr(float(rate_hz)).encode(), np.uint8).copy()
        self.buffers = [np.empty(0, np.uint8), np.empty(0, np.uint8)]
        # The samples of a block are copied into a writeable scratch array: numba compiles
        # (and caches) one kernel per argument type, and the CSV writer's arrays are writeable.
        self.scratch = np.empty(max([self._bounds(k)[1] - self._bounds(k)[0]
                                     for k in range(len(self.firsts))], default=1))

    def _bounds(self, k: int) -> tuple[int, int]:
        first = self.firsts[k]
        last = min(first + _BLOCK_BATCHES, self.n_batches)
        return int(self.starts[first]), int(self.starts[last])

    def __call__(self, k: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """Format block k; per stream, the (offsets, lengths) of its messages in the buffer."""
        first = self.firsts[k]
        last = min(first + _BLOCK_BATCHES, self.n_batches)
        local = self.starts[first:last + 1] - self.starts[first]
        header = _MAX_HEADER_BYTES + self.rate_text.size
        room = (last - first) * header + int(local[-1]) * _MAX_SAMPLE_BYTES
        if self.buffers[k % 2].size < room * len(self.streams):
            self.buffers[k % 2] = np.empty(room * len(self.streams), np.uint8)
        lo, hi = self._bounds(k)
        spans = []
        for s, stream in enumerate(self.streams):
            offsets = s * room + local[:-1] * _MAX_SAMPLE_BYTES + np.arange(last - first) * header
            lengths = np.empty(last - first, np.int64)
            samples = self.scratch[:hi - lo]
            samples[:] = stream.values[lo:hi]
            format_batch_messages(samples, local, self.sec[first:last], self.nsec[first:last],
                             self.rate_text, self.buffers[k % 2], offsets, lengths)
            spans.append((offsets, lengths))
        return spans


def _write_samples(writer: McapWriter, recording: Recording, streams: list[_Stream],
                   ids: list[int]) -> None:
    """Add every batch message in time order, the next block formatting in a worker thread."""
    starts, time_ns = _batch_plan(recording)
    blocks = _BlockFormatter(streams, starts, time_ns, recording.sample_rate_hz)
    n_blocks = len(blocks.firsts)
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="mcap-format") as pool:
        pending = pool.submit(blocks, 0)
        for k in range(n_blocks):
            spans = pending.result()
            if k + 1 < n_blocks:
                pending = pool.submit(blocks, k + 1)
            view = memoryview(blocks.buffers[k % 2])  # the writer copies each message
            first = blocks.firsts[k]
            for j in range(len(spans[0][0])):
                t = int(time_ns[first + j])
                for cid, (offsets, lengths) in zip(ids, spans, strict=True):
                    start = int(offsets[j])
                    writer.add_message(cid, log_time=t, publish_time=t, sequence=first + j,
                                       data=view[start:start + int(lengths[j])])


# ---------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------

def read_mcap(source: Source, *, name: str | None = None, topic: str | None = None,
              axis: str | None = None) -> Recording:
    """Read an MCAP recording: our JSON sample channels or a ROS 2 ``sensor_msgs/msg/Imu`` one.

    Parameters
    ----------
    source : str, path-like, bytes, bytearray, memoryview or binary file object
        The MCAP file, its content, or a file object holding it (from its current position to
        the end; one at position 0 that can seek is read in place, any other is read whole).
    name : str, optional
        What error messages and :attr:`Recording.source` call a source that is not a path
        (default: a file object's ``name``, else ``"<bytes>"`` / ``"<file object>"``).
    topic : str, optional
        The acceleration channel. Default: ``/accel`` when the file has that JSON channel,
        otherwise its first ROS 2 Imu channel.
    axis : {"x", "y", "z"}, optional
        ROS 2 Imu only: the ``linear_acceleration`` component (default ``"z"``).

    Returns
    -------
    Recording
        ``format="mcap"`` (JSON channels, with ``/tachometer`` and ``/mesh_force/*`` when
        present, scenario and ground truth from the ``scenario`` metadata record) or
        ``"ros2-imu"`` (acceleration only; sample rate and start from the header stamps).

    Raises
    ------
    RecordingError
        Not an MCAP file, truncated or corrupt (the library's or zstd's error is quoted), the
        topic missing (the topics present are listed; ``supply="topic"``), a message that is
        not a sample batch, batches that do not follow each other within half a sample (topic,
        message index and log time named), inconsistent sample rates, non-finite samples,
        channels of different lengths, or Imu stamps that are not increasing or not uniform.
        The messages are the same for every kind of source; only their ``where`` differs.
    """
    where = describe(source, name)
    with _mcap_stream(source, axis, where) as fh:
        return _read_open(fh, topic, axis, where)


@contextlib.contextmanager
def _mcap_stream(source: Source, axis: str | None, where: str) -> Iterator[BinaryIO]:
    """The checked axis, then the source opened and its MCAP magic checked, for the whole and
    the piecewise reader; an OS error while it is read is a :class:`RecordingError` of ``where``."""
    if axis is not None and axis not in AXES:
        raise RecordingError(f"axis must be 'x', 'y' or 'z' (given {quoted(axis)})", where,
                             supply="axis")
    try:
        with _opened(source, where) as fh:
            _check_magic(fh, where)
            _check_records(fh, where)
            yield fh
    except OSError as exc:
        raise io_error(exc, where, "read") from None


@contextlib.contextmanager
def _opened(source: Source, where: str) -> Iterator[BinaryIO]:
    """A seekable binary stream over the source, positioned at the start of the MCAP file."""
    if is_path(source):
        with open(source, "rb") as fh:  # type: ignore[arg-type]
            yield fh
    elif isinstance(source, bytes):
        yield io.BytesIO(source)  # shares the bytes, no copy
    elif is_bytes(source) or not _seekable_at_start(source):
        yield io.BytesIO(buffer_of(source, where))  # type: ignore[arg-type]
    else:
        yield source  # type: ignore[misc]


def _seekable_at_start(fh: Any) -> bool:
    """Whether a file object can be read in place: seekable and at offset 0 (MCAP offsets are
    from the start of the file)."""
    try:
        return bool(fh.seekable()) and fh.tell() == 0
    except (AttributeError, OSError):
        return False


def _check_magic(fh: BinaryIO, where: str) -> None:
    head = fh.read(len(MCAP_MAGIC))
    if not head:
        raise RecordingError("the file is empty; expected an MCAP recording", where)
    if head != MCAP_MAGIC:
        raise RecordingError("not an MCAP file: it does not start with the MCAP magic bytes",
                             where)
    fh.seek(0, io.SEEK_END)
    if fh.tell() < 2 * len(MCAP_MAGIC):
        raise RecordingError("the MCAP file is truncated: it holds only the magic bytes", where)
    fh.seek(-len(MCAP_MAGIC), io.SEEK_END)
    if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise RecordingError("the MCAP file is truncated: it does not end with the MCAP magic "
                             "bytes (the writer did not finish, or the file was cut short)",
                             where)
    fh.seek(0)


_OP_SCHEMA, _OP_CHANNEL, _OP_CHUNK, _OP_METADATA, _OP_FOOTER = 0x03, 0x04, 0x06, 0x0C, 0x02
#: Bytes of a chunk record before its compression name: start and end time, uncompressed size
#: and CRC (MCAP specification, "Chunk").
_CHUNK_HEAD = struct.Struct("<QQQI")


def _check_records(fh: BinaryIO, where: str) -> None:
    """Walk the file's top-level records and refuse what would cost more than the bounds
    before the ``mcap`` library reads any of it (:mod:`diagnostics.recordings._limits`).

    * Every chunk: its declared uncompressed size at most ``max_mcap_chunk_bytes``, all of
      them together at most :func:`~diagnostics.recordings._limits.decoded_bound` of the
      file's size, and the chunk inflated in blocks (never whole) to exactly that size: the
      library then inflates it once more, now known to be small (zstd is given the declared
      size as its output bound; lz4 has none, hence the measuring).
    * Schema, channel and metadata records: each at most ``max_metadata_bytes``, at most
      ``max_file_objects`` of each kind (distinct ids; the summary repeats them).

    Records are found by their lengths (opcode, u64 length), so the walk reads only the
    records' heads and the chunks; it stops at the footer.
    """
    settings = DEFAULT_SETTINGS
    fh.seek(0, io.SEEK_END)
    size = fh.tell()
    bound = decoded_bound(size)
    pos, inflated = len(MCAP_MAGIC), 0
    ids: dict[int, set[int]] = {_OP_SCHEMA: set(), _OP_CHANNEL: set()}
    metadata = 0
    while pos + 9 <= size:
        fh.seek(pos)
        opcode, length = struct.unpack("<BQ", fh.read(9))
        body = pos + 9
        if length > size - body:
            raise RecordingError(f"the MCAP file is corrupt or truncated: a record at byte {pos} "
                                 f"declares {length} bytes, past the end of the file", where)
        if opcode == _OP_CHUNK:
            inflated += _check_chunk(fh, body, length, pos, size, bound - inflated, where)
        elif opcode in (_OP_SCHEMA, _OP_CHANNEL, _OP_METADATA):
            kind = {_OP_SCHEMA: "schema", _OP_CHANNEL: "channel", _OP_METADATA: "metadata"}[opcode]
            if length > settings.max_metadata_bytes:
                raise RecordingError(f"a {kind} record at byte {pos} is {length} bytes, more than "
                                     f"this reader takes ({settings.max_metadata_bytes}); a "
                                     "recording's are a few kB", where)
            if opcode == _OP_METADATA:
                metadata += 1
                check_count(metadata, settings.max_file_objects, "metadata records", where)
            elif length >= 2:
                seen = ids[opcode]
                seen.add(struct.unpack("<H", fh.read(2))[0])
                check_count(len(seen), settings.max_file_objects, f"{kind}s", where)
        elif opcode == _OP_FOOTER:
            break
        pos = body + length
    fh.seek(0)


def _check_chunk(fh: BinaryIO, body: int, length: int, pos: int, size: int, room: int,
                 where: str) -> int:
    """One chunk record's checks (:func:`_check_records`); its uncompressed size."""
    head = fh.read(min(length, _CHUNK_HEAD.size + 4))
    if len(head) < _CHUNK_HEAD.size + 4:
        raise RecordingError(f"the MCAP file is corrupt or truncated: the chunk at byte {pos} "
                             "is too short for its header", where)
    declared = _CHUNK_HEAD.unpack_from(head)[2]
    name_length = struct.unpack_from("<I", head, _CHUNK_HEAD.size)[0]
    limit = DEFAULT_SETTINGS.max_mcap_chunk_bytes
    what = f"the chunk at byte {pos}"
    if declared > limit:
        raise RecordingError(f"{what} declares {declared} bytes uncompressed, more than this "
                             f"reader inflates in one chunk ({limit}; writers use 1-4 MiB): the "
                             "file is corrupt or a decompression bomb", where)
    if declared > room:
        raise too_large("the file's chunks together", "more than " + str(declared),
                        decoded_bound(size), size, where)
    if name_length > 64 or _CHUNK_HEAD.size + 4 + name_length + 8 > length:
        raise RecordingError(f"the MCAP file is corrupt: {what} has a compression name of "
                             f"{name_length} bytes", where)
    compression = fh.read(name_length).decode("utf-8", "replace")
    records_length = struct.unpack("<Q", fh.read(8))[0]
    if records_length > length - (_CHUNK_HEAD.size + 4 + name_length + 8):
        raise RecordingError(f"the MCAP file is corrupt: {what} declares {records_length} "
                             "bytes of records, more than the chunk holds", where)
    if compression not in ("", "zstd", "lz4"):
        return declared  # the library refuses what it cannot inflate
    if compression == "":
        real = records_length
    else:
        try:
            real = inflated_size(compression, fh.read(records_length), declared)
        except Exception as exc:  # noqa: BLE001 - zstd and lz4 raise their own types on damage
            raise _corrupt(exc, where) from exc
    if real > declared:
        raise RecordingError(f"{what} inflates to more than the {declared} bytes it declares; "
                             "the file is corrupt or a decompression bomb", where)
    if real < declared:
        raise RecordingError(f"the MCAP file is corrupt: {what} inflates to {real} bytes, "
                             f"not the {declared} it declares", where)
    return declared


def _corrupt(exc: BaseException, where: str) -> RecordingError:
    return RecordingError(f"the MCAP file is corrupt or truncated ({type(exc).__name__}: "
                          f"{_bounded(exc)})", where)


def _bounded(exc: BaseException) -> str:
    """A library's reason, cut to 2 x :data:`QUOTE_CHARS` characters (it may quote bytes)."""
    reason = str(exc)
    return reason if len(reason) <= 2 * QUOTE_CHARS else reason[:2 * QUOTE_CHARS] + "..."


def _topic_list(topics: Iterable[str]) -> str:
    """Topics as messages list them: each quoted to :data:`QUOTE_CHARS`, at most
    :data:`LISTED` of them."""
    names = sorted(set(topics))
    shown = [t if len(t) <= QUOTE_CHARS else quoted(t) for t in names[:LISTED]]
    more = len(names) - LISTED
    return (", ".join(shown) + (f" and {more} more" if more > 0 else "")) or "none"


def _guarded(items: Iterable[Any], where: str) -> Iterator[Any]:
    """Iterate a library iterator, turning its errors on damaged bytes into RecordingError.

    The ``mcap`` reader raises many kinds of errors on damaged input (McapError, struct.error,
    zstandard.ZstdError, KeyError, UnicodeDecodeError, ...), so all but ours are converted;
    only the library's own calls are inside the ``try``.
    """
    it = iter(items)
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - see the docstring
            raise _corrupt(exc, where) from exc
        yield item


def _call(fn: Any, where: str) -> Any:
    """Call a library function under the same error conversion as :func:`_guarded`."""
    try:
        return fn()
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001 - see _guarded
        raise _corrupt(exc, where) from exc


def _read_open(fh: BinaryIO, topic: str | None, axis: str | None, where: str) -> Recording:
    """Find the channels (from the summary, or by one pass when there is none), choose the
    acceleration channel and read it as JSON batches or as ROS 2 Imu."""
    reader = _call(lambda: make_reader(fh), where)
    summary = _call(reader.get_summary, where)
    if summary is not None:
        channels, schemas = dict(summary.channels), dict(summary.schemas)
    else:  # a valid file without a summary section: find the channels by reading it once
        channels, schemas = {}, {}
        for schema, channel, _ in _guarded(reader.iter_messages(log_time_order=False), where):
            channels[channel.id] = channel
            if schema is not None:
                schemas[schema.id] = schema
    chosen = _choose_channel(channels, schemas, topic, where)
    scenario, ground_truth = _read_metadata(reader, where)
    if chosen.message_encoding == "cdr":
        fh.seek(0)
        return _read_imu(fh, chosen, axis or DEFAULT_AXIS, scenario, ground_truth, where)
    if axis is not None:
        raise RecordingError(f"axis selects a component of a ROS 2 Imu channel; {chosen.topic} "
                             "is a JSON sample channel", where, supply="axis")
    counts = summary.statistics.channel_message_counts if summary and summary.statistics else {}
    return _read_json(reader, channels, chosen.topic, counts, scenario, ground_truth, where)


def _choose_channel(channels: dict[int, Channel], schemas: dict[int, Schema],
                    topic: str | None, where: str) -> Channel:
    """The acceleration channel: ``topic``, else ``/accel``, else the first ROS 2 Imu channel."""
    ordered = [channels[k] for k in sorted(channels)]
    present = _topic_list(c.topic for c in ordered)
    if topic is not None:
        matches = [c for c in ordered if c.topic == topic]
        if not matches:
            raise RecordingError(f"no topic {quoted(topic)} in the file; topics present: {present}",
                                 where, supply="topic")
        usable = [c for c in matches if c.message_encoding == "json" or is_imu(c, schemas)]
        if not usable:
            schema = schemas.get(matches[0].schema_id)
            raise RecordingError(f"topic {quoted(topic)} carries "
                                 f"{quoted(matches[0].message_encoding)} messages of schema "
                                 f"{quoted(schema.name if schema else 'none')}; "
                                 "readable are JSON sample channels and "
                                 f"{IMU_TYPES[0]}", where, supply="topic")
        return usable[0]
    for c in ordered:
        if c.topic == TOPIC_ACCEL and c.message_encoding == "json":
            return c
    for c in ordered:
        if is_imu(c, schemas):
            return c
    raise RecordingError(f"no {TOPIC_ACCEL} topic (JSON samples) and no {IMU_TYPES[0]} channel; "
                         f"topics present: {present}; choose the acceleration channel by its "
                         "topic", where, supply="topic")


def _read_metadata(reader: Any, where: str) -> tuple[dict[str, Any] | None,
                                                    dict[str, Any] | None]:
    """Scenario and ground truth from the ``scenario`` metadata record (or None, None)."""
    scenario = ground_truth = None
    for record in _guarded(reader.iter_metadata(), where):
        if record.name != "scenario":
            continue
        scenario = _metadata_json(record.metadata, "json", where)
        ground_truth = _metadata_json(record.metadata, "ground_truth", where)
    return scenario, ground_truth


def _metadata_json(metadata: dict[str, str], key: str, where: str) -> dict[str, Any] | None:
    if key not in metadata:
        return None
    try:
        value = loads_json(metadata[key], None)  # depth and digits bounded before parsing
    except InputError as exc:
        raise RecordingError(f"metadata record 'scenario', key {key!r}, is not usable JSON "
                             f"({exc.reason})", where) from None
    if value is not None and not isinstance(value, dict):
        raise RecordingError(f"metadata record 'scenario', key {key!r}, must hold a JSON "
                             "object or null", where)
    return value


# --- JSON sample channels ----------------------------------------------------------------------

@dataclass
class _Sink:
    """Samples and per-message facts of one topic, parsed as messages arrive."""

    topic: str
    where: str
    expected_messages: int = 0
    values: np.ndarray = field(default_factory=lambda: np.empty(0))
    n: int = 0
    start_ns: list[int] = field(default_factory=list)
    rates: list[float] = field(default_factory=list)
    counts: list[int] = field(default_factory=list)
    log_times: list[int] = field(default_factory=list)

    def add(self, data: bytes, log_time: int) -> None:
        buf = np.frombuffer(data, dtype=np.uint8)
        self._reserve(buf.size // 2 + 1)
        ok, sec, nsec, rate, count = parse_batch_message(buf, self.values, self.n)
        if not ok:
            sec, nsec, rate, samples = _decode_json(data, self._place(len(self.counts), log_time),
                                                    self.where)
            count = samples.size
            self._reserve(count)
            self.values[self.n:self.n + count] = samples
        self.n += count
        self.start_ns.append(int(sec) * 1_000_000_000 + int(nsec))
        self.rates.append(float(rate))
        self.counts.append(int(count))
        self.log_times.append(int(log_time))

    def _reserve(self, extra: int) -> None:
        need = self.n + extra
        if need <= self.values.size:
            return
        size = max(need, 2 * self.values.size)
        if len(self.counts) == 1 and self.expected_messages > 1:
            # After the first message: the whole topic at its size, so that there is no
            # regrowing (and no trimming copy at the end) for uniform batches.
            size = max(need, self.n * self.expected_messages + extra)
        grown = np.empty(size)
        grown[:self.n] = self.values[:self.n]
        self.values = grown

    def _place(self, index: int, log_time: int) -> str:
        return f"topic {self.topic}, message {index} (log time {log_time} ns)"

    def finish(self) -> tuple[np.ndarray, float, int]:
        """(samples, sample rate, first sample's time in ns) after checking the batches."""
        if not self.counts:
            raise RecordingError(f"topic {self.topic} has no messages", self.where)
        start = np.array(self.start_ns, dtype=np.int64)
        counts = np.array(self.counts, dtype=np.int64)
        values = self.values[:self.n]
        if np.any(np.diff(start) < 0):  # another writer's order: sort batches by time
            order = np.argsort(start, kind="stable")
            edges = np.concatenate([[0], np.cumsum(counts)])
            values = np.concatenate([values[edges[k]:edges[k + 1]] for k in order])
            start, counts = start[order], counts[order]
            self.log_times = [self.log_times[k] for k in order]
            self.rates = [self.rates[k] for k in order]
        rate = self._check_rates()
        self._check_contiguous(start, counts, rate)
        self._check_finite(values, counts)
        if self.values.size > 1.25 * self.n + 1024:
            values = values.copy()  # give back the over-reservation
        values.flags.writeable = False
        return values, rate, int(start[0])

    def _check_rates(self) -> float:
        rates = np.array(self.rates)
        rate = rates[0]
        if not (math.isfinite(rate) and rate > 0):
            raise RecordingError(f"{self._place(0, self.log_times[0])}: sample_rate_hz must be "
                                 f"a positive number (given {float(rate)!r})", self.where)
        bad = np.flatnonzero(np.abs(rates - rate) > 1e-9 * rate)
        if bad.size:
            k = int(bad[0])
            raise RecordingError(f"{self._place(k, self.log_times[k])}: sample_rate_hz is "
                                 f"{float(rates[k])!r} but the first message has "
                                 f"{float(rate)!r}; one topic "
                                 "must keep one sample rate", self.where)
        return float(rate)

    def _check_contiguous(self, start: np.ndarray, counts: np.ndarray, rate: float) -> None:
        step_ns = 1e9 / rate
        expected = start[:-1] + counts[:-1] * step_ns
        gap = start[1:] - expected
        bad = np.flatnonzero(np.abs(gap) > 0.5 * step_ns)
        if bad.size:
            k = int(bad[0]) + 1
            raise RecordingError(
                f"{self._place(k, self.log_times[k])}: the batch starts at "
                f"{start[k] / 1e9:.9f} s but the previous one's {counts[k - 1]} samples end at "
                f"{expected[k - 1] / 1e9:.9f} s, a {'gap' if gap[k - 1] > 0 else 'overlap'} of "
                f"{abs(gap[k - 1]) / step_ns:.3g} samples; batches must follow each other "
                "within half a sample", self.where)

    def _check_finite(self, values: np.ndarray, counts: np.ndarray) -> None:
        finite = np.isfinite(values)
        if finite.all():
            return
        i = int(np.argmin(finite))
        edges = np.cumsum(counts)
        k = int(np.searchsorted(edges, i, side="right"))
        j = i - (int(edges[k - 1]) if k else 0)
        raise RecordingError(f"{self._place(k, self.log_times[k])}: sample {j} is "
                             f"{float(values[i])!r}; every sample must be a finite number",
                             self.where)


def _decode_json(data: bytes, place: str, where: str) -> tuple[int, int, float, np.ndarray]:
    """The slow, general path: ``json.loads`` and a structural check."""
    try:
        msg = loads_json(data, None)  # depth and digits bounded before parsing
    except InputError as exc:
        raise RecordingError(f"{place} is not usable JSON ({exc.reason})", where) from None
    stamp = msg.get("timestamp") if isinstance(msg, dict) else None
    ok = (isinstance(stamp, dict) and isinstance(stamp.get("sec"), int)
          and isinstance(stamp.get("nsec"), int) and stamp["sec"] >= 0
          and 0 <= stamp["nsec"] < 1_000_000_000
          and isinstance(msg.get("sample_rate_hz"), int | float)
          and isinstance(msg.get("samples"), list))
    if not ok:
        raise RecordingError(f"{place} is not a sample batch: expected {{\"timestamp\": {{\"sec\","
                             " \"nsec\"}, \"sample_rate_hz\": number, \"samples\": [numbers]}",
                             where)
    try:
        samples = np.array(msg["samples"], dtype=np.float64)
    except (TypeError, ValueError):
        raise RecordingError(f"{place}: samples must be a list of numbers", where) from None
    if samples.ndim != 1:
        raise RecordingError(f"{place}: samples must be a flat list of numbers", where)
    return stamp["sec"], stamp["nsec"], float(msg["sample_rate_hz"]), samples


def _parse_behind(items: Iterable[tuple[_Sink, bytes, int]]) -> None:
    """Feed (sink, data, log time) to the sinks, parsing in a worker thread.

    The main thread runs the ``mcap`` reader (file reads and zstd decompression, which release
    the GIL) while the worker parses the previous group of messages with the numba kernel
    (which releases it too); a single worker keeps each topic's messages in order.
    """
    def parse(group: list[tuple[_Sink, bytes, int]]) -> None:
        for sink, data, log_time in group:
            sink.add(data, log_time)

    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="mcap-parse") as pool:
        pending = None
        group: list[tuple[_Sink, bytes, int]] = []
        for item in items:
            group.append(item)
            if len(group) == _PARSE_GROUP:
                if pending is not None:
                    pending.result()  # at most two groups of messages in memory
                pending = pool.submit(parse, group)
                group = []
        if pending is not None:
            pending.result()
        parse(group)


def _companion_topics(channels: dict[int, Channel], accel_topic: str) -> dict[str, str]:
    """Other JSON topics of the record, by role: ``tachometer`` or a mesh-force key."""
    out = {}
    for c in channels.values():
        if c.message_encoding != "json" or c.topic == accel_topic:
            continue
        if c.topic == TOPIC_TACHOMETER:
            out[c.topic] = "tachometer"
        match = _MESH_TOPIC.match(c.topic)
        if match and is_mesh_key(match.group(1)):
            out[c.topic] = match.group(1)
    return out


def _read_json(reader: Any, channels: dict[int, Channel], accel_topic: str,
               counts: dict[int, int], scenario: dict[str, Any] | None,
               ground_truth: dict[str, Any] | None, where: str) -> Recording:
    roles = _companion_topics(channels, accel_topic)
    topics = [accel_topic, *roles]
    per_topic = {t: sum(n for cid, n in counts.items() if cid in channels
                        and channels[cid].topic == t) for t in topics}
    sinks = {t: _Sink(t, where, per_topic[t]) for t in topics}
    # In log-time order the mcap library opens a chunk when its first message is due; in
    # insert order it decompresses every chunk and queues all their messages before yielding
    # the first (mcap 1.x InsertOrderQueue): the whole decompressed file, 370 MB more at 30 M
    # samples of two channels.
    messages = _guarded(reader.iter_messages(topics=topics, log_time_order=True), where)
    _parse_behind(((sinks[channel.topic], message.data, message.log_time)
                   for _, channel, message in messages))
    accel, rate, start_ns = sinks[accel_topic].finish()
    tach = None
    forces: dict[str, np.ndarray] = {}
    for topic, role in roles.items():
        values = _matching(sinks[topic], accel.size, rate, start_ns, accel_topic, where)
        if role == "tachometer":
            tach = values
        else:
            forces[role] = values
    return Recording(
        sample_rate_hz=rate,
        start_time_s=start_ns / 1e9,
        acceleration_m_s2=accel,
        tachometer_v=tach,
        mesh_forces_n={k: forces[k] for k in mesh_key_order(list(forces))},
        scenario=scenario,
        ground_truth=ground_truth,
        source=where,
        format="mcap",
    )


def _matching(sink: _Sink, n: int, rate: float, start_ns: int, accel_topic: str,
              where: str) -> np.ndarray:
    """A companion topic's samples, checked to share the acceleration's clock."""
    values, own_rate, own_start = sink.finish()
    if abs(own_rate - rate) > 1e-9 * rate:
        raise RecordingError(f"topic {sink.topic} is sampled at {own_rate!r} Hz but "
                             f"{accel_topic} at {rate!r} Hz; channels must share one clock",
                             where)
    if abs(own_start - start_ns) > 0.5e9 / rate or values.size != n:
        raise RecordingError(f"topic {sink.topic} has {values.size} samples from "
                             f"{own_start / 1e9:.9f} s but {accel_topic} has {n} from "
                             f"{start_ns / 1e9:.9f} s; channels must cover the same samples",
                             where)
    return values


# --- ROS 2 sensor_msgs/msg/Imu -----------------------------------------------------------------

def _read_imu(fh: BinaryIO, channel: Channel, axis: str, scenario: dict[str, Any] | None,
              ground_truth: dict[str, Any] | None, where: str) -> Recording:
    """One ``linear_acceleration`` component of a ROS 2 Imu channel (:mod:`.ros2_imu`)."""
    reader = _call(lambda: make_reader(fh, decoder_factories=[decoder_factory()]), where)
    messages = _guarded(reader.iter_decoded_messages(topics=[channel.topic]), where)
    topic = channel.topic if len(channel.topic) <= QUOTE_CHARS else quoted(channel.topic)
    return imu_recording((decoded for _, _, _, decoded in messages), topic, axis,
                         scenario, ground_truth, where)


# --- In pieces ---------------------------------------------------------------------------------

def iter_mcap_segments(source: Source, max_samples: int, *, name: str | None = None,
                       topic: str | None = None, axis: str | None = None) -> Iterator[Recording]:
    """Consecutive pieces of an MCAP recording, read message by message.

    Parameters
    ----------
    source : str, path-like, bytes, bytearray, memoryview or binary file object
    max_samples : int
        Samples per piece (>= 3; :mod:`diagnostics.recordings._pieces`).
    name, topic, axis
        As for :func:`read_mcap`.

    Yields
    ------
    Recording
        Pieces whose samples, concatenated, are :func:`read_mcap`'s, each with the record's
        sample rate, scenario and ground truth.

    Raises
    ------
    RecordingError
        As :func:`read_mcap`, when the iteration reaches the fault. Each batch is checked as it
        arrives (sample rate, continuity with the previous batch of its topic, finite samples),
        with :func:`read_mcap`'s messages.

    Notes
    -----
    JSON channels of a file with chunk indexes (every file :func:`write_mcap` writes) are read
    in log-time order, a chunk at a time: the reader holds the chunks being merged and about
    one piece. A file without a summary or chunk indexes, and a ROS 2 Imu channel (one sample
    per message), are read whole and then cut.
    """
    where = describe(source, name)
    with _mcap_stream(source, axis, where) as fh:
        yield from _segments_open(fh, max_samples, topic, axis, where)


def _segments_open(fh: BinaryIO, max_samples: int, topic: str | None, axis: str | None,
                   where: str) -> Iterator[Recording]:
    reader = _call(lambda: make_reader(fh), where)
    summary = _call(reader.get_summary, where)
    if summary is None or not summary.chunk_indexes:
        fh.seek(0)
        yield from sliced(_read_open(fh, topic, axis, where), max_samples)
        return
    channels, schemas = dict(summary.channels), dict(summary.schemas)
    chosen = _choose_channel(channels, schemas, topic, where)
    scenario, ground_truth = _read_metadata(reader, where)
    if chosen.message_encoding == "cdr":
        fh.seek(0)
        yield from sliced(_read_imu(fh, chosen, axis or DEFAULT_AXIS, scenario, ground_truth,
                                    where), max_samples)
        return
    if axis is not None:
        raise RecordingError(f"axis selects a component of a ROS 2 Imu channel; {chosen.topic} "
                             "is a JSON sample channel", where, supply="axis")
    roles = _companion_topics(channels, chosen.topic)
    forces = mesh_key_order([r for r in roles.values() if r != "tachometer"])
    order = [chosen.topic] + [t for t, r in roles.items() if r == "tachometer"] \
        + [next(t for t, r in roles.items() if r == key) for key in forces]
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    for t in order:
        if counts and not any(n for cid, n in counts.items()
                              if cid in channels and channels[cid].topic == t):
            raise RecordingError(f"topic {t} has no messages", where)
    streams = {t: _TopicBatches(t, where) for t in order}
    accel = streams[chosen.topic]
    cutter: PieceCutter | None = None
    unchecked = order[1:]  # companions whose clock is still to be compared with accel's
    messages = _guarded(reader.iter_messages(topics=order, log_time_order=True), where)
    for _, channel, message in messages:
        stream = streams[channel.topic]
        stream.add(message.data, message.log_time)
        if accel.counts and unchecked:
            for t in [t for t in unchecked if streams[t].counts]:
                _same_clock(streams[t], accel, where)
                unchecked.remove(t)
        if cutter is None and accel.counts:
            cutter = PieceCutter(max_samples, _piece_maker(accel, "tachometer_v" if
                                 TOPIC_TACHOMETER in order[1:2] else None, forces,
                                 scenario, ground_truth, where))
        ready = min(s.available for s in streams.values())
        if ready and cutter is not None:
            yield from cutter.add(np.stack([s.take(ready) for s in [streams[t] for t in order]]))
        elif max(s.available for s in streams.values()) > max_samples + _MAX_LAG:
            _lagging(streams, order, where)
    if not accel.counts:
        raise RecordingError(f"topic {chosen.topic} has no messages", where)
    for t in order[1:]:
        if not streams[t].counts:
            raise RecordingError(f"topic {t} has no messages", where)
    if any(s.available for s in streams.values()):
        _lagging(streams, order, where)
    assert cutter is not None
    yield from cutter.close()


#: Samples one topic may run ahead of another before the reader calls their clocks different.
_MAX_LAG = 1 << 20


def _piece_maker(accel: _TopicBatches, tachometer: str | None, forces: list[str],
                 scenario: dict[str, Any] | None, ground_truth: dict[str, Any] | None,
                 where: str) -> Any:
    """``make(channels, first)`` for the pieces (rows: acceleration, tachometer, forces)."""
    rate = accel.rates[0]
    start_s = accel.first_ns / 1e9

    def make(rows: np.ndarray, first: int) -> Recording:
        for row in rows:
            row.flags.writeable = False
        k = 2 if tachometer else 1
        return Recording(
            sample_rate_hz=rate,
            start_time_s=start_s if first == 0 else start_s + first / rate,
            acceleration_m_s2=rows[0],
            tachometer_v=rows[1] if tachometer else None,
            mesh_forces_n={key: rows[k + i] for i, key in enumerate(forces)},
            scenario=scenario, ground_truth=ground_truth, source=where, format="mcap")

    return make


def _same_clock(stream: _TopicBatches, accel: _TopicBatches, where: str) -> None:
    """A companion topic's first batch: the acceleration's rate and first sample."""
    rate = accel.rates[0]
    if abs(stream.rates[0] - rate) > 1e-9 * rate:
        raise RecordingError(f"topic {stream.topic} is sampled at {stream.rates[0]!r} Hz but "
                             f"{accel.topic} at {rate!r} Hz; channels must share one clock",
                             where)
    if abs(stream.first_ns - accel.first_ns) > 0.5e9 / rate:
        raise RecordingError(f"topic {stream.topic} starts at {stream.first_ns / 1e9:.9f} s but "
                             f"{accel.topic} at {accel.first_ns / 1e9:.9f} s; channels must "
                             "cover the same samples", where)


def _lagging(streams: dict[str, _TopicBatches], order: list[str], where: str) -> None:
    """Refuse topics that do not cover the same samples (one has samples the other lacks)."""
    accel = streams[order[0]]
    for t in order[1:]:
        s = streams[t]
        if s.total != accel.total:
            raise RecordingError(f"topic {t} has {s.total} samples from "
                                 f"{s.first_ns / 1e9:.9f} s but {accel.topic} has "
                                 f"{accel.total} from {accel.first_ns / 1e9:.9f} s; channels "
                                 "must cover the same samples", where)


class _TopicBatches:
    """One topic's batches as they arrive, each checked against the previous one."""

    def __init__(self, topic: str, where: str) -> None:
        self.topic = topic
        self.where = where
        self.parts: list[np.ndarray] = []
        self.available = 0
        self.total = 0
        self.first_ns = 0
        self.rates: list[float] = []  # the first only, and
        self.counts: list[int] = []  # the number of messages so far (len)
        self.prev: tuple[int, int] | None = None  # previous batch's (start ns, count)

    def _place(self, index: int, log_time: int) -> str:
        return f"topic {self.topic}, message {index} (log time {log_time} ns)"

    def add(self, data: bytes, log_time: int) -> None:
        k = len(self.counts)
        buf = np.frombuffer(data, dtype=np.uint8)
        scratch = np.empty(buf.size // 2 + 1)
        ok, sec, nsec, rate, count = parse_batch_message(buf, scratch, 0)
        if ok:
            samples = scratch[:count].copy()
        else:
            sec, nsec, rate, samples = _decode_json(data, self._place(k, log_time), self.where)
            count = samples.size
        start = int(sec) * 1_000_000_000 + int(nsec)
        rate = float(rate)
        if k == 0:
            if not (math.isfinite(rate) and rate > 0):
                raise RecordingError(f"{self._place(0, log_time)}: sample_rate_hz must be "
                                     f"a positive number (given {rate!r})", self.where)
            self.rates.append(rate)
            self.first_ns = start
        else:
            first_rate = self.rates[0]
            if abs(rate - first_rate) > 1e-9 * first_rate:
                raise RecordingError(f"{self._place(k, log_time)}: sample_rate_hz is "
                                     f"{rate!r} but the first message has {first_rate!r}; one "
                                     "topic must keep one sample rate", self.where)
            assert self.prev is not None
            step_ns = 1e9 / first_rate
            expected = self.prev[0] + self.prev[1] * step_ns
            gap = start - expected
            if abs(gap) > 0.5 * step_ns:
                raise RecordingError(
                    f"{self._place(k, log_time)}: the batch starts at {start / 1e9:.9f} s but "
                    f"the previous one's {self.prev[1]} samples end at {expected / 1e9:.9f} s, "
                    f"a {'gap' if gap > 0 else 'overlap'} of {abs(gap) / step_ns:.3g} samples; "
                    "batches must follow each other within half a sample", self.where)
        finite = np.isfinite(samples)
        if not finite.all():
            j = int(np.argmin(finite))
            raise RecordingError(f"{self._place(k, log_time)}: sample {j} is "
                                 f"{float(samples[j])!r}; every sample must be a finite number",
                                 self.where)
        self.prev = (start, int(count))
        self.counts.append(int(count))
        if count:
            self.parts.append(samples)
            self.available += int(count)
            self.total += int(count)

    def take(self, n: int) -> np.ndarray:
        """The next ``n`` samples (``n <= available``)."""
        out = []
        need = n
        while need:
            head = self.parts[0]
            if head.size <= need:
                out.append(self.parts.pop(0))
                need -= head.size
            else:
                out.append(head[:need])
                self.parts[0] = head[need:]
                need = 0
        self.available -= n
        return out[0] if len(out) == 1 else np.concatenate(out)


def mcap_length(source: Source, *, name: str | None = None, topic: str | None = None,
                axis: str | None = None) -> tuple[int, float | None, bool]:
    """(samples, rate or None, exact) of the acceleration channel, from the summary's message
    count and the first message: JSON channels count messages x the first batch's samples
    (not exact when batches differ), a ROS 2 Imu channel its messages (exact, no rate). A file
    without a summary or statistics is read whole."""
    where = describe(source, name)
    try:
        with _opened(source, where) as fh:
            _check_magic(fh, where)
            _check_records(fh, where)
            reader = _call(lambda: make_reader(fh), where)
            summary = _call(reader.get_summary, where)
            if summary is None or summary.statistics is None or not summary.chunk_indexes:
                fh.seek(0)
                record = _read_open(fh, topic, axis, where)
                return record.n_samples, record.sample_rate_hz, True
            channels, schemas = dict(summary.channels), dict(summary.schemas)
            chosen = _choose_channel(channels, schemas, topic, where)
            count = sum(n for cid, n in summary.statistics.channel_message_counts.items()
                        if cid in channels and channels[cid].topic == chosen.topic)
            if chosen.message_encoding == "cdr":
                return count, None, True
            if count == 0:
                raise RecordingError(f"topic {chosen.topic} has no messages", where)
            messages = _guarded(reader.iter_messages(topics=[chosen.topic]), where)
            _, _, message = next(iter(messages))
            stream = _TopicBatches(chosen.topic, where)
            stream.add(message.data, message.log_time)
            return count * stream.counts[0], stream.rates[0], count == 1
    except OSError as exc:
        raise io_error(exc, where, "read") from None
