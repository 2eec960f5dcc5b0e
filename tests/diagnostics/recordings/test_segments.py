"""Reading a recording as consecutive pieces (read_segments): the pieces are the whole read.

A 10-minute record at 51.2 kHz is 30 million samples per channel; a diagnosis that reads it
piece by piece must see exactly the samples, clock and metadata the whole read gives, and the
same refusals of a damaged file, wherever in the file the damage is.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer

from diagnostics.errors import RecordingError
from diagnostics.recordings import (
    Recording,
    csv_format,
    read_recording,
    read_segments,
    recording_length,
    write_recording,
)
from diagnostics.recordings._pieces import piece_bounds

SCENARIO = {"gearset": {"sun_teeth": 28, "planet_teeth": 26, "ring_teeth": 80, "n_planets": 4}}
TRUTH = {"faults": [{"member": "planet", "planet": 2, "runout_um": 10.0}]}


def _record(n: int = 20_011, rate: float = 51_200.0, start: float = 0.25) -> Recording:
    """Noise and a once-per-revolution pulse train: every sample distinct, so any shifted,
    dropped or repeated sample shows."""
    rng = np.random.default_rng(3)
    tach = np.where(np.arange(n) % 512 < 8, 5.0, 0.0)
    return Recording(rate, start, rng.standard_normal(n), tach, scenario=SCENARIO,
                     ground_truth=TRUTH)


def assert_pieces_are_the_record(pieces: list[Recording], whole: Recording,
                                 max_samples: int) -> None:
    """Concatenated samples equal; each piece on the whole record's clock, with its metadata."""
    assert [p.n_samples for p in pieces] == [b - a for a, b in
                                             piece_bounds(whole.n_samples, max_samples)]
    np.testing.assert_array_equal(np.concatenate([p.acceleration_m_s2 for p in pieces]),
                                  whole.acceleration_m_s2)
    if whole.tachometer_v is not None:
        np.testing.assert_array_equal(np.concatenate([p.tachometer_v for p in pieces]),
                                      whole.tachometer_v)
    first = 0
    for piece in pieces:
        assert piece.sample_rate_hz == whole.sample_rate_hz
        assert piece.start_time_s == pytest.approx(
            whole.start_time_s + first / whole.sample_rate_hz, abs=1e-12)
        assert (piece.format, piece.source) == (whole.format, whole.source)
        assert (piece.scenario, piece.ground_truth) == (whole.scenario, whole.ground_truth)
        first += piece.n_samples


@pytest.mark.parametrize("extension", ["csv", "mcap"])
def test_pieces_of_a_contract_file_are_the_whole_read(tmp_path: Path, extension: str) -> None:
    """The project's own writer's files: pieces of 3000 samples, a last piece shorter."""
    path = tmp_path / f"run.{extension}"
    write_recording(_record(), path)
    whole = read_recording(path)
    pieces = list(read_segments(path, max_samples=3000))
    assert len(pieces) == 7 and pieces[-1].n_samples == 20_011 - 6 * 3000
    assert_pieces_are_the_record(pieces, whole, 3000)


def test_csv_pieces_across_read_blocks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Read blocks much smaller than a piece, and pieces smaller than a block, cut the same
    samples: block boundaries fall inside pieces and pieces inside blocks."""
    path = tmp_path / "run.csv"
    write_recording(_record(), path)
    whole = read_recording(path)
    monkeypatch.setattr(csv_format, "READ_BLOCK_BYTES", 4096)
    assert_pieces_are_the_record(list(read_segments(path, max_samples=1001)), whole, 1001)
    assert_pieces_are_the_record(list(read_segments(path, max_samples=3)), whole, 3)
    np.testing.assert_array_equal(read_recording(path).acceleration_m_s2,
                                  whole.acceleration_m_s2)


def test_a_remainder_of_one_sample_borrows_one() -> None:
    """A record has at least 2 samples: 10 samples in pieces of 3 are 3, 3, 2, 2."""
    assert piece_bounds(10, 3) == [(0, 3), (3, 6), (6, 8), (8, 10)]
    assert piece_bounds(9, 3) == [(0, 3), (3, 6), (6, 9)]
    assert piece_bounds(2, 5) == [(0, 2)]


@pytest.mark.parametrize("max_samples", [2, 0, 2.5, True])
def test_max_samples_below_three_is_refused(tmp_path: Path, max_samples: object) -> None:
    """Pieces of fewer than 3 samples cannot always be cut into records of >= 2."""
    path = tmp_path / "run.csv"
    write_recording(_record(100), path)
    with pytest.raises(RecordingError, match="max_samples must be an integer of at least 3"):
        read_segments(path, max_samples=max_samples)  # type: ignore[arg-type]


def _csv_with_gap(tmp_path: Path, n: int, gap_row: int) -> Path:
    """A CSV at 1 kHz whose time jumps by 2 steps before row ``gap_row`` (0-based): a dropped
    sample."""
    t = np.arange(n + 1, dtype=float)
    t = np.delete(t, gap_row) / 1000.0
    text = "time_s,acceleration_m_s2\n" + "".join(f"{x:.12f},{i}\n" for i, x in enumerate(t))
    path = tmp_path / "gap.csv"
    path.write_text(text)
    return path


@pytest.mark.parametrize("gap_row", [300, 301, 299])
def test_a_time_jump_at_a_piece_boundary_is_refused(tmp_path: Path, gap_row: int) -> None:
    """A dropped sample right at (or next to) the boundary between two pieces of 100 is the
    same fault, with the same message, as in the whole read; the pieces before it come out."""
    path = _csv_with_gap(tmp_path, 1000, gap_row)
    with pytest.raises(RecordingError) as whole:
        read_recording(path)
    assert f"not uniform at row {gap_row + 1} " in str(whole.value)
    pieces = []
    with pytest.raises(RecordingError) as segmented:
        pieces.extend(read_segments(path, max_samples=100))
    assert str(segmented.value) == str(whole.value)
    assert len(pieces) <= gap_row // 100


def test_a_time_jump_at_a_read_block_boundary_is_refused(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The time check runs across the boundary between two read blocks: a jump between the
    last row of one and the first of the next is found, at its row."""
    path = _csv_with_gap(tmp_path, 3000, 0)
    line = len(path.read_bytes().splitlines(keepends=True)[1])  # bytes per data row
    rows_per_block = 4096 // line
    path = _csv_with_gap(tmp_path, 3000, rows_per_block)
    monkeypatch.setattr(csv_format, "READ_BLOCK_BYTES", 4096)
    with pytest.raises(RecordingError, match=rf"not uniform at row {rows_per_block + 1} "):
        list(read_segments(path, max_samples=500))


def _json_mcap(path: Path, messages: list[tuple[str, int, dict]]) -> Path:
    """An MCAP file of JSON batches (topic, log time ns, message) by the mcap library's
    writer (chunked, indexed, with a summary)."""
    with open(path, "wb") as fh:
        writer = Writer(fh, chunk_size=2048)
        writer.start()
        schema = writer.register_schema("x", "jsonschema", b"{}")
        ids: dict[str, int] = {}
        for topic, log_time, message in messages:
            if topic not in ids:
                ids[topic] = writer.register_channel(topic, "json", schema)
            writer.add_message(ids[topic], log_time=log_time, data=json.dumps(message).encode(),
                               publish_time=log_time)
        writer.finish()
    return path


def _batches(topic: str = "/accel", count: int = 6, size: int = 100,
             rate: float = 1000.0) -> list[tuple[str, int, dict]]:
    """``count`` contiguous batches of ``size`` samples at ``rate``."""
    out = []
    for k in range(count):
        t_ns = round(k * size * 1e9 / rate)
        samples = [math.sin(0.1 * (k * size + i)) for i in range(size)]
        out.append((topic, t_ns, {"timestamp": {"sec": t_ns // 10**9, "nsec": t_ns % 10**9},
                                  "sample_rate_hz": rate, "samples": samples}))
    return out


def _gap(messages: list) -> None:
    messages[4][2]["timestamp"]["nsec"] += 100_000_000


def _rate(messages: list) -> None:
    messages[3][2]["sample_rate_hz"] = 2000.0


def _nan(messages: list) -> None:
    messages[5][2]["samples"][7] = float("nan")


def _short_tachometer(messages: list) -> None:
    messages.extend(_batches("/tachometer", count=4))


@pytest.mark.parametrize("damage", [_gap, _rate, _nan, _short_tachometer])
def test_damaged_mcap_is_refused_with_the_whole_reads_message(tmp_path: Path, damage) -> None:
    """A lost batch, a changed rate, a NaN sample, a tachometer that stops early: each found
    while reading piece by piece, in pieces that end before the damage, with the message the
    whole read gives."""
    messages = _batches()
    damage(messages)
    if damage is not _short_tachometer:
        messages.extend(_batches("/tachometer"))
    path = _json_mcap(tmp_path / "damaged.mcap", sorted(messages, key=lambda m: m[1]))
    with pytest.raises(RecordingError) as whole:
        read_recording(path)
    with pytest.raises(RecordingError) as segmented:
        list(read_segments(path, max_samples=150))
    assert str(segmented.value) == str(whole.value)


def test_mcap_pieces_with_mesh_forces_keep_every_channel(tmp_path: Path) -> None:
    """Acceleration, tachometer and mesh forces of the writer's file come out piece by piece,
    each channel in its place."""
    record = _record(9_001)
    rng = np.random.default_rng(5)
    forces = {k: rng.standard_normal(record.n_samples) for k in ("sp1", "sp2", "rp1", "rp2")}
    record = Recording(record.sample_rate_hz, record.start_time_s, record.acceleration_m_s2,
                       record.tachometer_v, forces, SCENARIO, TRUTH)
    path = tmp_path / "forces.mcap"
    write_recording(record, path)
    whole = read_recording(path)
    pieces = list(read_segments(path, max_samples=2500))
    assert_pieces_are_the_record(pieces, whole, 2500)
    for key in forces:
        np.testing.assert_array_equal(np.concatenate([p.mesh_forces_n[key] for p in pieces]),
                                      whole.mesh_forces_n[key])


# --- Bounded refusals ------------------------------------------------------------------------

#: Peak memory allowed to refuse a 1 GB file, bytes (the interpreter with numpy, numba and the
#: kernels is about 200 MB of it).
REFUSAL_PEAK_BYTES = 500 * 2**20

_CHILD = """
import sys
import tracemalloc
from diagnostics.errors import RecordingError
from diagnostics.recordings import read_recording, read_segments
path, how = sys.argv[1], sys.argv[2]
try:
    if how == "whole":
        read_recording(path)
    else:
        for _ in read_segments(path, max_samples=1 << 16):
            pass
    print("accepted")
except RecordingError as exc:
    print(str(exc))
status = open("/proc/self/status").read()
print(int(status.split("VmHWM:")[1].split()[0]) * 1024)
"""


def _sparse(path: Path, head: bytes, size: int, tail: bytes = b"") -> Path:
    """``head``, NUL bytes up to ``size``, then ``tail``: a hole in the file, no disk writes."""
    with open(path, "wb") as fh:
        fh.write(head)
        fh.truncate(size)
        if tail:
            fh.seek(size)
            fh.write(tail)
    return path


def _refuse_in_child(path: Path, how: str) -> tuple[str, int]:
    """(error message, peak resident memory in bytes) of reading ``path`` in a fresh
    interpreter, so that the peak is this read's alone."""
    root = Path(__file__).resolve().parents[3]
    result = subprocess.run([sys.executable, "-c", _CHILD, str(path), how], cwd=root,
                            env={**os.environ, "PYTHONPATH": str(root)}, capture_output=True,
                            text=True, timeout=120, check=True)
    message, peak = result.stdout.strip().rsplit("\n", 1)
    return message, int(peak)


@pytest.mark.parametrize(("how", "suffix"), [("whole", ".csv"), ("segments", ".csv"),
                                             ("whole", ".txt"), ("segments", ".txt")])
def test_a_header_then_a_gigabyte_of_nul_bytes_is_refused_in_bounded_memory(
        tmp_path: Path, how: str, suffix: str) -> None:
    """A valid header followed by 1 GB of NUL bytes (a disk that lost its data) is refused
    by its second line, within 500 MB, with at most 40 of the bytes quoted; reading it whole
    used to take 10.7 GB. The contract's CSV and delimited text alike."""
    path = _sparse(tmp_path / f"nul{suffix}", b"time_s,acceleration_m_s2,tachometer_v\n", 2**30)
    message, peak = _refuse_in_child(path, how)
    assert message.startswith(f"{path}: line 2 (from byte 38) is longer than")
    assert "\\x00" * 40 + "'" in message and "\\x00" * 41 not in message
    assert len(message) < 500
    assert peak < REFUSAL_PEAK_BYTES, peak


def test_a_300_mb_cell_is_refused_with_a_bounded_message(tmp_path: Path) -> None:
    """One cell of 300 MB inside a row (between valid cells and rows): refused by its line,
    in bounded memory, quoting 40 characters of it."""
    head = b"time_s,acceleration_m_s2\n0.000,1.0\n0.001,"
    path = _sparse(tmp_path / "cell.csv", head, 300 * 2**20, b",2.0\n0.002,3.0\n")
    message, peak = _refuse_in_child(path, "segments")
    assert message.startswith(f"{path}: line 3 (from byte {len(head) - 6}) is longer than")
    assert len(message) < 500
    assert peak < REFUSAL_PEAK_BYTES, peak


@pytest.mark.parametrize("cell", ["x" * 5000, "9" * 5000, "1e" + "9" * 2000, " " * 3000 + "z" * 100])
def test_a_long_bad_cell_is_quoted_to_40_characters(tmp_path: Path, cell: str) -> None:
    """A cell of thousands of characters (shorter than a read block) is named by row and
    column, 40 characters of it quoted, by the whole read and the segmented one alike."""
    path = tmp_path / "long.csv"
    path.write_text(f"time_s,acceleration_m_s2\n0.000,1.0\n0.001,{cell}\n0.002,3.0\n")
    with pytest.raises(RecordingError, match=r"row 2 \(line 3\), column 2") as whole:
        read_recording(path)
    with pytest.raises(RecordingError) as segmented:
        list(read_segments(path, max_samples=3))
    assert str(segmented.value) == str(whole.value)
    assert len(whole.value.reason) < 200
    assert cell.strip()[:40] in whole.value.reason and cell.strip()[:41] not in whole.value.reason


def test_a_long_column_name_is_quoted_to_40_characters(tmp_path: Path) -> None:
    """An unknown column named by a 100 kB string is refused quoting 40 characters of it."""
    path = tmp_path / "header.csv"
    path.write_text("time_s,acceleration_m_s2," + "q" * 100_000 + "\n0,1,2\n0.001,1,2\n")
    with pytest.raises(RecordingError, match=r"unknown column 'q{40}'\.\.\. \(100000 characters"
                                             r"\) \(column 3 of the header\)") as err:
        read_recording(path)
    assert len(err.value.reason) < 400


# --- Acquisition formats, written by their own libraries -------------------------------------

def _signals(n: int = 5003) -> tuple[np.ndarray, np.ndarray]:
    """A noisy acceleration and a 0/5 V pulse train, every acceleration sample distinct."""
    rng = np.random.default_rng(11)
    return rng.standard_normal(n), np.where(np.arange(n) % 97 < 3, 5.0, 0.0)


def _wav_int16(path: Path) -> dict:
    from scipy.io import wavfile

    accel, tach = _signals()
    frames = np.stack([accel / 8, tach / 8], axis=1)
    wavfile.write(path.with_suffix(".wav"), 25_600, (frames * 32767).astype(np.int16))
    return {"channel": 0, "tachometer_channel": 1, "units": "g"}


def _wav_float(path: Path) -> dict:
    from scipy.io import wavfile

    wavfile.write(path.with_suffix(".wav"), 25_600, _signals()[0].astype(np.float32))
    return {}


def _mat_v5(path: Path) -> dict:
    import scipy.io

    accel, tach = _signals()
    scipy.io.savemat(path.with_suffix(".mat"), {"vib": accel[:, None], "tach": tach[:, None],
                                                "fs": 25_600.0})
    return {"channel": "vib", "tachometer_channel": "tach"}


def _mat_v73(path: Path) -> dict:
    import h5py

    accel, tach = _signals()
    with h5py.File(path.with_suffix(".mat"), "w", userblock_size=512) as f:
        # MATLAB stores an N x 1 column as HDF5 shape (1, N); chunked as MATLAB writes it.
        for key, data in (("vib", accel[None, :]), ("tach", tach[:, None])):
            f.create_dataset(key, data=data, chunks=True).attrs["MATLAB_class"] = \
                np.bytes_("double")
    with open(path.with_suffix(".mat"), "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file".ljust(128, b" "))
    return {"channel": "vib", "tachometer_channel": "tach", "sample_rate_hz": 25_600.0}


def _tdms(path: Path) -> dict:
    from nptdms import ChannelObject, TdmsWriter

    accel, tach = _signals()
    props = {"wf_increment": 1.0 / 25_600, "wf_start_offset": 0.0}
    with TdmsWriter(path.with_suffix(".tdms")) as writer:
        for part in np.array_split(np.arange(accel.size), 3):  # three segments, as DAQmx logs
            writer.write_segment([ChannelObject("Vibration", "ai0", accel[part], properties=props),
                                  ChannelObject("Vibration", "tach", tach[part], properties=props)])
    return {"channel": "Vibration/ai0", "tachometer_channel": "Vibration/tach"}


def _text(path: Path) -> dict:
    accel, tach = _signals()
    lines = [f"{i / 25_600:.9f};{a:.6f};{b:g}".replace(".", ",") for i, (a, b)
             in enumerate(zip(accel, tach, strict=True))]
    path.with_suffix(".txt").write_text("Time [s];vib;tach\n" + "\n".join(lines) + "\n")
    return {"channel": "vib", "tachometer_channel": "tach"}


_WRITERS = {"wav-int16": (_wav_int16, ".wav"), "wav-float": (_wav_float, ".wav"),
            "mat-v5": (_mat_v5, ".mat"), "mat-v7.3": (_mat_v73, ".mat"),
            "tdms": (_tdms, ".tdms"), "text": (_text, ".txt")}


@pytest.mark.parametrize("kind", list(_WRITERS))
def test_pieces_of_an_acquisition_file_are_the_whole_read(tmp_path: Path, kind: str) -> None:
    """Files written by each format's own library (scipy, h5py, npTDMS) or by hand (text):
    the pieces, with the acceleration and tachometer chosen, are the whole read's samples."""
    write, suffix = _WRITERS[kind]
    options = write(tmp_path / "rec")
    path = (tmp_path / "rec").with_suffix(suffix)
    whole = read_recording(path, **options)
    pieces = list(read_segments(path, max_samples=1000, **options))
    assert len(pieces) == 6
    assert_pieces_are_the_record(pieces, whole, 1000)


@pytest.mark.parametrize("how", ["bytes", "file object"])
@pytest.mark.parametrize("kind", list(_WRITERS))
def test_content_and_file_objects_read_as_the_path_does(tmp_path: Path, kind: str,
                                                        how: str) -> None:
    """An upload reaches the readers as an open file or as bytes, never as a path: the samples
    must be the path's, whole and in pieces (a reader that reads its source twice, as the text
    survey does, must not find the file object spent the second time)."""
    write, suffix = _WRITERS[kind]
    options = write(tmp_path / "rec")
    path = (tmp_path / "rec").with_suffix(suffix)
    whole = read_recording(path, **options)
    fmt = "text" if suffix == ".txt" else suffix[1:]

    def source():
        return path.read_bytes() if how == "bytes" else open(path, "rb")  # noqa: SIM115

    as_given = read_recording(source(), format=fmt, name="upload", **options)
    np.testing.assert_array_equal(as_given.acceleration_m_s2, whole.acceleration_m_s2)
    np.testing.assert_array_equal(as_given.tachometer_v, whole.tachometer_v)
    assert as_given.sample_rate_hz == whole.sample_rate_hz
    pieces = list(read_segments(source(), max_samples=1000, format=fmt, name="upload",
                                **options))
    assert_pieces_are_the_record(pieces, as_given, 1000)


@pytest.mark.parametrize("kind", ["wav-float", "mat-v7.3", "tdms"])
def test_a_nan_in_a_later_piece_is_named_by_its_index_in_the_record(tmp_path: Path,
                                                                      kind: str) -> None:
    """A non-finite sample found in piece 4 is named by its index in the whole record, as the
    whole read names it; the pieces before it come out."""
    write, suffix = _WRITERS[kind]
    path = (tmp_path / "rec").with_suffix(suffix)
    options = write(tmp_path / "rec")
    _put_nan(kind, path, 3456)
    with pytest.raises(RecordingError) as whole:
        read_recording(path, **options)
    assert "at sample index 3456" in str(whole.value)
    pieces: list[Recording] = []
    with pytest.raises(RecordingError) as segmented:
        pieces.extend(read_segments(path, max_samples=1000, **options))
    assert str(segmented.value) == str(whole.value)
    assert len(pieces) == 3


def test_a_time_jump_in_a_text_file_is_refused_across_blocks_and_pieces(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Delimited text read in small blocks: a dropped row far from the first block is found
    by the survey, before any piece, with the whole read's message (the step and where)."""
    from diagnostics.recordings import text_format

    t = np.delete(np.arange(3001), 2000) / 1000.0
    path = tmp_path / "gap.txt"
    path.write_text("Time\tvib\n" + "".join(f"{x:.3f}\t{i}\n" for i, x in enumerate(t)))
    with pytest.raises(RecordingError, match=r"step 0\.00\d+ after sample index 1999") as whole:
        read_recording(path)
    monkeypatch.setattr(text_format, "READ_BLOCK_BYTES", 1024)
    pieces: list[Recording] = []
    with pytest.raises(RecordingError) as segmented:
        pieces.extend(read_segments(path, max_samples=100))
    assert str(segmented.value) == str(whole.value) and not pieces


def _put_nan(kind: str, path: Path, index: int) -> None:
    """Write a NaN over sample ``index`` of the acceleration, with the format's library."""
    if kind == "wav-float":
        from scipy.io import wavfile

        rate, data = wavfile.read(path)
        data = data.copy()
        data[index] = np.nan
        wavfile.write(path, rate, data)
    elif kind == "mat-v7.3":
        import h5py

        with h5py.File(path, "r+") as f:
            f["vib"][0, index] = np.nan
    else:
        from nptdms import ChannelObject, TdmsFile, TdmsWriter

        old = TdmsFile.read(path)
        accel, tach = old["Vibration"]["ai0"][:], old["Vibration"]["tach"][:]
        accel[index] = np.nan
        props = dict(old["Vibration"]["ai0"].properties)
        with TdmsWriter(path) as writer:
            writer.write_segment([ChannelObject("Vibration", "ai0", accel, properties=props),
                                  ChannelObject("Vibration", "tach", tach, properties=props)])


# --- The length before the read ------------------------------------------------------------

@pytest.mark.parametrize("kind", ["csv", "mcap", *_WRITERS])
def test_recording_length_tells_the_whole_reads_length(tmp_path: Path, kind: str) -> None:
    """From metadata or a count: the number of samples and the rate the whole read gives
    (exact where the format stores them; an MCAP file's from its message count and first
    batch, a text file's from its first 64 KiB)."""
    if kind in ("csv", "mcap"):
        path, options = tmp_path / f"rec.{kind}", {}
        write_recording(_record(), path)
    else:
        write, suffix = _WRITERS[kind]
        options = write(tmp_path / "rec")
        path = (tmp_path / "rec").with_suffix(suffix)
    whole = read_recording(path, **options)
    length = recording_length(path, **options)
    if length.exact:
        assert length.n_samples == whole.n_samples
    else:
        assert length.n_samples == pytest.approx(whole.n_samples, rel=0.05)
    assert length.exact == (kind not in ("mcap", "text"))
    assert length.sample_rate_hz == pytest.approx(whole.sample_rate_hz, rel=1e-9)
    assert length.duration_s == pytest.approx(whole.duration_s, rel=0.05)


def test_recording_length_of_a_long_text_file_is_an_estimate(tmp_path: Path) -> None:
    """A text file longer than 64 KiB is measured by its first lines, scaled by its size:
    within 10 % for rows of about the same length (here 5 to 6 characters of time)."""
    t = np.arange(40_000) / 1000.0
    path = tmp_path / "long.txt"
    path.write_text("time\tvib\n" + "".join(f"{x:.3f}\t{np.sin(x):.6f}\n" for x in t))
    length = recording_length(path)
    assert not length.exact
    assert length.n_samples == pytest.approx(40_000, rel=0.1)
    assert length.sample_rate_hz == pytest.approx(1000.0)


# --- Memory --------------------------------------------------------------------------------

@pytest.mark.parametrize(("extension", "n", "bound"), [("csv", 10**6, 4e6),
                                                        ("mcap", 2 * 10**6, 16e6)])
def test_pieces_are_read_in_memory_bounded_by_the_piece(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, extension: str, n: int,
        bound: float) -> None:
    """Millions of samples of two channels (16 bytes a sample) in pieces of 2**14 samples:
    the allocations at their peak stay under the bound (pieces and 64 KiB CSV blocks; for MCAP
    the 4 MiB chunk being decompressed and its messages), while the whole read needs all the
    samples (16 and 32 MB)."""
    path = tmp_path / f"long.{extension}"
    write_recording(_record(n), path)
    monkeypatch.setattr(csv_format, "READ_BLOCK_BYTES", 1 << 16)
    list(read_segments(path, max_samples=1 << 14))  # numba's first calls and imports, untraced
    tracemalloc.start()
    try:
        read = sum(piece.n_samples for piece in read_segments(path, max_samples=1 << 14))
        segmented_peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        read_recording(path)
        whole_peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert read == n
    assert whole_peak > 16 * n
    assert segmented_peak < bound, segmented_peak


@pytest.mark.parametrize("last", ["abc,1\n", "nan,1\n", ",1\n"])
def test_a_bad_last_time_is_refused_before_any_piece(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, last: str) -> None:
    """The pieces' rate comes from the first and last times; when the last time is not a
    number there is none, and the file is refused with the whole read's message before any
    piece, though blocks full of good rows come first."""
    path = tmp_path / "bad_end.csv"
    rows = "".join(f"{i / 1000:.3f},{i}\n" for i in range(2000))
    path.write_text("time_s,acceleration_m_s2\n" + rows + last)
    monkeypatch.setattr(csv_format, "READ_BLOCK_BYTES", 4096)
    with pytest.raises(RecordingError, match=r"row 2001 \(line 2002\), column 1") as whole:
        read_recording(path)
    pieces: list[Recording] = []
    with pytest.raises(RecordingError) as segmented:
        pieces.extend(read_segments(path, max_samples=100))
    assert str(segmented.value) == str(whole.value) and not pieces
