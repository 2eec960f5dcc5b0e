"""Hostile files, each built by the test (tests/hostile_files.py): refused with a message that
names the unit or count and its bound, in a fresh interpreter whose memory is measured.

The memory bounds are those the service promises a worker: at most 512 MB over its idle size
while the file is refused, and within 50 MB of it afterwards.
"""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import pytest

from diagnostics.errors import RecordingError
from diagnostics.recordings import read_recording, read_segments
from diagnostics.settings import DEFAULT_SETTINGS
from tests import hostile_files as hostile

PEAK_BOUND = 512 * 2**20
RETAINED_BOUND = 50 * 2**20
#: A hostile file is refused within this many seconds of reading time (the refusals take 0.1-0.8 s
#: on a quiet machine; the bound is the issue's, loose enough for a loaded CI runner).
REFUSED_WITHIN_S = 5.0


def _refused_within_bounds(path: Path, *words: str, **options: object) -> dict:
    result = hostile.measure_read(path, **options)
    assert result["outcome"] == "refused", result
    for word in words:
        assert word in result["message"], result["message"]
    assert result["peak_over_idle"] <= PEAK_BOUND, result
    assert result["retained"] <= RETAINED_BOUND, result
    assert result["seconds"] <= REFUSED_WITHIN_S, result
    return result


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
@pytest.mark.parametrize("declared", [True, False], ids=["declared", "lying"])
def test_mcap_chunk_bombs_are_refused_in_bounded_memory(tmp_path: Path, compression: str,
                                                        declared: bool) -> None:
    """3 GiB of zeros in one chunk: refused on the declared size, or, when the chunk declares
    its small real size, as soon as the inflating passes it."""
    path = tmp_path / "bomb.mcap"
    path.write_bytes(hostile.mcap_chunk_bomb(compression, declared=declared))
    words = (("declares 3221225472 bytes uncompressed", str(DEFAULT_SETTINGS.max_mcap_chunk_bytes))
             if declared else ("inflates to more than",))
    _refused_within_bounds(path, "decompression bomb", *words)


def test_mcap_scenario_nested_100000_deep_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "deep.mcap"
    path.write_bytes(hostile.mcap_deep_metadata(100_000))
    _refused_within_bounds(path, "metadata record 'scenario'",
                           f"nests more than {DEFAULT_SETTINGS.max_nesting_depth} levels")


def test_mcap_scenario_within_the_depth_is_read() -> None:
    """The bound is not a refusal of nesting: 60 levels of metadata read back as written."""
    data = hostile._mcap({"json": '{"a":' + "[" * 60 + "]" * 60 + "}", "ground_truth": "null"},
                         "")
    record = read_recording(data, format="mcap")
    assert record.scenario is not None
    depth, value = 0, record.scenario["a"]
    while isinstance(value, list):
        depth += 1
        value = value[0] if value else None
    assert depth == 60


def test_mcap_chunks_together_past_the_file_bound_are_refused() -> None:
    """Each chunk within its bound, but together more than 16 times the file (or 64 MiB):
    zstd frames of 15 MiB of zeros, 8 of them in a 40 kB file."""
    import zstandard

    frame = zstandard.ZstdCompressor().compress(bytes(15 << 20))
    data = bytearray(hostile._mcap(None, "zstd", lambda _chunk: frame))
    pos = hostile._chunks(bytes(data))[0]
    import struct

    struct.pack_into("<Q", data, pos + 9 + 16, 15 << 20)  # an honest chunk of 15 MiB
    length = struct.unpack_from("<Q", data, pos + 1)[0]
    chunk = bytes(data[pos:pos + 9 + length])
    bomb = bytes(data[:pos]) + chunk * 8 + bytes(data[pos + 9 + length:])
    with pytest.raises(RecordingError, match="the file's chunks together"):
        read_recording(bomb, format="mcap")


def test_mat_v5_zlib_bomb_is_refused_in_bounded_memory(tmp_path: Path) -> None:
    """1 GB of zeros in a 1 MB compressed variable: counted in 1 MiB blocks up to 64 MiB."""
    path = tmp_path / "bomb.mat"
    path.write_bytes(hostile.mat_v5_bomb())
    assert path.stat().st_size < 2**20
    _refused_within_bounds(path, "decompression bomb", "67108864 bytes",
                           sample_rate_hz=1000.0)


def test_mat_v5_compressed_variable_within_the_bound_is_read() -> None:
    """A compressed variable of 1 MB of zeros (1000 times its size, under the 64 MiB floor)."""
    data = hostile.mat_v5_bomb(2**20)
    record = read_recording(data, format="mat", sample_rate_hz=1000.0)
    assert record.n_samples == 2**17 and not record.acceleration_m_s2.any()


def test_hdf5_declaring_1e10_samples_is_refused_in_bounded_memory(tmp_path: Path) -> None:
    path = hostile.hdf5_declaring(tmp_path / "declare.mat")
    result = _refused_within_bounds(path, "variable 'x'", "80000000000 bytes",
                                    sample_rate_hz=1000.0)
    assert "(1, 10000000000)" in result["message"]
    with pytest.raises(RecordingError, match="80000000000 bytes"):
        next(read_segments(path, max_samples=1 << 20, sample_rate_hz=1000.0))


def test_hdf5_deflate_chunk_inflating_past_its_size_is_refused(tmp_path: Path) -> None:
    """A chunk of 8 kB whose stored deflate stream holds 64 MiB: HDF5's filter would grow its
    buffer to all of it."""
    import h5py

    path = tmp_path / "chunk.mat"
    with h5py.File(path, "w") as f:
        ds = f.create_dataset("x", shape=(1, 4096), dtype="f8", chunks=(1, 1024),
                              compression="gzip")
        ds.attrs["MATLAB_class"] = np.bytes_(b"double")
        ds.id.write_direct_chunk((0, 0), zlib.compress(bytes(64 << 20)))
    with pytest.raises(RecordingError, match="inflates to more than its 8192 bytes"):
        read_recording(path, sample_rate_hz=1000.0)


def test_tdms_with_1_5_million_objects_is_refused_in_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "flood.tdms"
    path.write_bytes(hostile.tdms_objects())
    _refused_within_bounds(path, "1500000 objects in segment 1",
                           str(DEFAULT_SETTINGS.max_file_objects), sample_rate_hz=1000.0)


def test_tdms_listings_over_all_segments_are_bounded() -> None:
    """Segments each under the per-segment bound, listing more than max_object_listings in
    all (65 segments of 4096)."""
    per = DEFAULT_SETTINGS.max_file_objects
    segments = DEFAULT_SETTINGS.max_object_listings // per + 1
    data = hostile.tdms_objects(per, segments=segments)
    with pytest.raises(RecordingError, match=r"object listings \(all segments\)"):
        read_recording(data, format="tdms", sample_rate_hz=1000.0)


def _mcap_with_channels(n: int) -> bytes:
    """A recording's MCAP file with ``n`` extra (empty) channels registered."""
    import io

    from diagnostics.recordings import mcap_format as m
    from diagnostics.recordings._mcap_writer import McapWriter

    record = hostile._recording()
    out = io.BytesIO()
    writer = McapWriter(out, compression="", compress=None, chunk_size=m.CHUNK_SIZE, crcs=False)
    writer.start(profile="", library="hostile")
    streams = m._streams(record, "hostile")
    ids = m._register(writer, streams)
    for i in range(n):
        writer.register_channel(f"/extra/{i}", "json", 1, {})
    m._write_samples(writer, record, streams, ids)
    writer.finish()
    return out.getvalue()


def test_mcap_channels_are_counted_up_to_the_bound() -> None:
    bound = DEFAULT_SETTINGS.max_file_objects
    assert read_recording(_mcap_with_channels(bound - 1), format="mcap").n_samples == 2000
    with pytest.raises(RecordingError, match=f"declares {bound + 1} channels, more than this "
                                             f"reader takes \\({bound}\\)"):
        read_recording(_mcap_with_channels(bound), format="mcap")


def test_an_mcap_metadata_record_over_its_bound_is_refused() -> None:
    big = "x" * (DEFAULT_SETTINGS.max_metadata_bytes + 1)
    data = hostile._mcap({"json": "null", "ground_truth": "null", "note": big}, "")
    with pytest.raises(RecordingError, match=r"a metadata record at byte \d+ is \d+ bytes, more "
                                             "than this reader takes"):
        read_recording(data, format="mcap")
