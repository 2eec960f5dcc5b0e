"""Hostile inputs, each built here from a few kB to a few MB: decompression bombs, files that
declare far more than they hold, object floods, and text nested or numbered past any parser.

Shared by the reader tests (tests/diagnostics/recordings/test_hostile_files.py), the HTTP
tests (tests/service/http/test_hostile_requests.py) and ``bench/bombs.py``. Sizes are those of
the attacks the service was shown to fail on: 3 GiB MCAP chunks, a 1 GB MAT v5 variable, an
HDF5 dataset of 1e10 samples, 1.5 million TDMS objects.
"""

from __future__ import annotations

import functools
import io
import struct
import zlib
from pathlib import Path

import numpy as np

#: Inflated size of the MCAP chunk bombs (3 GiB).
MCAP_BOMB_BYTES = 3 << 30
#: Inflated size of the MAT v5 bomb's variable (1 GB of float64 zeros).
MAT_BOMB_BYTES = 10**9
#: Samples the HDF5 file declares.
HDF5_DECLARED_SAMPLES = 10**10
#: Objects of the TDMS flood.
TDMS_OBJECTS = 1_500_000
_BLOCK = 1 << 24


@functools.lru_cache(maxsize=2)
def zstd_zeros(n: int, content_size: bool = True) -> bytes:
    """One zstd frame of ``n`` zero bytes (3 GiB: 98 kB, 0.7 s), streamed from 16 MiB blocks."""
    import zstandard

    out = io.BytesIO()
    with zstandard.ZstdCompressor(level=3).stream_writer(
            out, closefd=False, size=n if content_size else -1) as writer:
        block = bytes(_BLOCK)
        for _ in range(n // _BLOCK):
            writer.write(block)
        writer.write(bytes(n % _BLOCK))
    return out.getvalue()


@functools.lru_cache(maxsize=1)
def lz4_zeros(n: int) -> bytes:
    """Concatenated lz4 frames of 4 MiB zeros, ``n`` bytes in all (3 GiB: 13 MB; lz4's ratio
    is at most about 250, so the frame is built once and repeated)."""
    import lz4.frame

    unit = 1 << 22
    frame = lz4.frame.compress(bytes(unit))
    return frame * (n // unit)


def _recording(scenario: dict | None = None):  # noqa: ANN202 - a Recording
    from diagnostics.recordings import Recording

    t = np.arange(2000) / 1000.0
    return Recording(sample_rate_hz=1000.0, start_time_s=0.0,
                     acceleration_m_s2=np.sin(2 * np.pi * 50 * t), tachometer_v=None,
                     mesh_forces_n={}, scenario=scenario, ground_truth=None)


def _mcap(metadata: dict[str, str] | None, compression: str, compress=None) -> bytes:  # noqa: ANN001
    """A small MCAP recording written by the project's writer with its chunks compressed by
    ``compress`` (a function of the chunk's bytes)."""
    from diagnostics.recordings import mcap_format as m
    from diagnostics.recordings._mcap_writer import McapWriter

    record = _recording()
    out = io.BytesIO()
    writer = McapWriter(out, compression=compression, compress=compress,
                        chunk_size=m.CHUNK_SIZE, crcs=False)
    writer.start(profile="", library="hostile")
    if metadata is not None:
        writer.add_metadata("scenario", metadata)
    streams = m._streams(record, "hostile")
    ids = m._register(writer, streams)
    m._write_samples(writer, record, streams, ids)
    writer.finish()
    return out.getvalue()


def _chunks(data: bytes) -> list[int]:
    """Byte offsets of the top-level chunk records of an MCAP file."""
    pos, found = 8, []
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if opcode == 0x06:
            found.append(pos)
        if opcode == 0x02:
            break
        pos += 9 + length
    return found


def mcap_chunk_bomb(compression: str, *, declared: bool = True) -> bytes:
    """An MCAP recording whose one chunk inflates to :data:`MCAP_BOMB_BYTES` of zeros.

    ``declared``: the chunk says so (its uncompressed size is 3 GiB); otherwise it declares the
    small size of the real records and lies (zstd then inflates by the frame's content size).
    """
    bomb = zstd_zeros(MCAP_BOMB_BYTES) if compression == "zstd" else lz4_zeros(MCAP_BOMB_BYTES)
    data = bytearray(_mcap(None, compression, lambda _chunk: bomb))
    if declared:
        for pos in _chunks(bytes(data)):
            struct.pack_into("<Q", data, pos + 9 + 16, MCAP_BOMB_BYTES)
    return bytes(data)


def mcap_deep_metadata(depth: int = 100_000) -> bytes:
    """An MCAP recording whose scenario metadata is JSON arrays nested ``depth`` deep."""
    import zstandard

    from diagnostics.recordings.mcap_format import ZSTD_PARAMETERS

    deep = "[" * depth + "]" * depth
    compress = zstandard.ZstdCompressor(compression_params=ZSTD_PARAMETERS).compress
    return _mcap({"json": deep, "ground_truth": "null"}, "zstd", compress)


def mat_v5_bomb(n_bytes: int = MAT_BOMB_BYTES) -> bytes:
    """A MATLAB v5 file holding one zlib-compressed double vector ``x`` of ``n_bytes`` zeros
    (1 GB: 1 MB of file). MATLAB "MAT-File Format": 128-byte header, then a ``miCOMPRESSED``
    element whose inflated content is a ``miMATRIX`` element."""
    n = n_bytes // 8
    name = b"x"
    sub = (struct.pack("<II", 6, 8) + struct.pack("<II", 6, 0)          # array flags: double
           + struct.pack("<II", 5, 8) + struct.pack("<ii", 1, n)        # dimensions 1 x n
           + struct.pack("<HH", len(name), 1) + name.ljust(4, b"\0")    # name, small format
           + struct.pack("<II", 9, n * 8))                              # miDOUBLE, then data
    head = struct.pack("<II", 14, len(sub) + n * 8) + sub
    body = _zlib_of_zeros(head, n * 8)
    header = b"MATLAB 5.0 MAT-file, hostile".ljust(116, b" ") + bytes(8) \
        + struct.pack("<H", 0x0100) + b"IM"
    return header + struct.pack("<II", 15, len(body)) + body


def _zlib_of_zeros(head: bytes, n_zeros: int) -> bytes:
    """The zlib stream of ``head`` then ``n_zeros`` zero bytes, built in a fraction of a second:
    after a full flush deflate forgets its history, so the compressed form of a block of zeros
    is the same every time and is repeated; the Adler-32 trailer is computed over all of it."""
    deflate = zlib.compressobj(6)
    start = deflate.compress(head) + deflate.flush(zlib.Z_FULL_FLUSH)
    block = bytes(_BLOCK)
    repeats, rest = divmod(n_zeros, _BLOCK)
    unit = deflate.compress(block) + deflate.flush(zlib.Z_FULL_FLUSH) if repeats else b""
    tail = deflate.compress(bytes(rest)) + deflate.flush()
    adler = zlib.adler32(head)
    for _ in range(repeats):
        adler = zlib.adler32(block, adler)
    adler = zlib.adler32(bytes(rest), adler)
    return start + unit * repeats + tail[:-4] + struct.pack(">I", adler)


def hdf5_declaring(path: Path, samples: int = HDF5_DECLARED_SAMPLES) -> Path:
    """A MATLAB v7.3 (HDF5) file with a double ``1 x samples`` variable of which no chunk is
    written (HDF5 reads fill values for it): a few kB declaring 80 GB."""
    import h5py

    with h5py.File(path, "w") as f:
        ds = f.create_dataset("x", shape=(1, samples), dtype="f8", chunks=(1, 1 << 16))
        ds.attrs["MATLAB_class"] = np.bytes_(b"double")
        ds[0, :4] = 1.0
    return path


def tdms_objects(n_objects: int = TDMS_OBJECTS, *, segments: int = 1) -> bytes:
    """A TDMS file of ``segments`` segments, each listing ``n_objects`` channels without data
    (1.5 M: 36 MB; NI "TDMS File Format Internal Structure": lead-in, then the metadata's object
    count and per object its path, no raw data index, no properties)."""
    objects = [b"/'g'/'c%d'" % i for i in range(n_objects)]
    meta = b"".join(struct.pack("<I", len(p)) + p + struct.pack("<II", 0xFFFFFFFF, 0)
                    for p in objects)
    meta = struct.pack("<I", n_objects) + meta
    lead = b"TDSm" + struct.pack("<IIQQ", (1 << 1) | (1 << 2), 4713, len(meta), len(meta))
    return (lead + meta) * segments


def deep_json(depth: int = 5000) -> str:
    """A gear-set JSON object holding arrays nested ``depth`` deep."""
    return '{"gearset": ' + "[" * depth + "]" * depth + "}"


def deep_toml(depth: int = 50_000) -> str:
    """TOML text of an array nested ``depth`` deep."""
    return "[gearset]\nsun_teeth = " + "[" * depth + "]" * depth + "\n"


def long_integer_json(digits: int = 5000) -> str:
    """A gear-set JSON object whose tooth count has ``digits`` digits."""
    return '{"gearset": {"sun_teeth": 1' + "0" * (digits - 1) + "}}"


#: The child that reads a hostile file and reports its memory: the readers' libraries are
#: imported before "idle" is taken, so the peak over idle is the read's own.
_CHILD = r"""
import gc, json, sys, time
import h5py, lz4.frame, nptdms, scipy.io, zstandard
from diagnostics.errors import InputError
from diagnostics.recordings import read_recording
from diagnostics.recordings import mat_format, mcap_format, tdms_format
def status(key):
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) * 1024 for line in fh if line.startswith(key))
def rss():
    return status("VmRSS:")
options = json.loads(sys.argv[2])
gc.collect()
idle = rss()
start = time.perf_counter()
try:
    read_recording(sys.argv[1], **options)
    outcome, message = "read", ""
except InputError as exc:
    outcome, message = "refused", str(exc)
seconds = time.perf_counter() - start
peak = status("VmHWM:")  # this image's peak (ru_maxrss keeps the parent's across exec)
gc.collect()
print(json.dumps({"outcome": outcome, "message": message, "seconds": seconds, "idle": idle,
                  "peak_over_idle": peak - idle, "retained": rss() - idle}))
"""


def measure_read(path: Path, **options: object) -> dict:
    """Read ``path`` with ``read_recording`` in a fresh interpreter; its outcome ("read" or
    "refused"), message, seconds, and peak and retained memory over its idle size (bytes).
    The idle size is taken after the imports, and the peak is the kernel's high-water mark of
    the process's resident set (``VmHWM``), which is never below the idle size, so
    ``peak_over_idle`` is what the read added."""
    import json
    import os
    import subprocess
    import sys

    repo = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(repo), os.environ.get("PYTHONPATH",
                                                                                   "")])}
    done = subprocess.run([sys.executable, "-c", _CHILD, str(path), json.dumps(options)],
                          capture_output=True, text=True, env=env, timeout=120, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])
