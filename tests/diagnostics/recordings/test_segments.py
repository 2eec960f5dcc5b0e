"""Reading a recording as consecutive pieces (read_segments): the pieces are the whole read.

A 10-minute record at 51.2 kHz is 30 million samples per channel; a diagnosis that reads it
piece by piece must see exactly the samples, clock and metadata the whole read gives, and the
same refusals of a damaged file, wherever in the file the damage is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from diagnostics.errors import RecordingError
from diagnostics.recordings import Recording, csv_format, read_recording, read_segments, write_recording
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
