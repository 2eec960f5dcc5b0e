"""CSV recordings (contract, section "Recordings"): layout, printed precision, side file.

File layout
-----------
A header row, then one row per sample, ``\\n`` line ends, columns in this order (the contract,
docs/contract.md, "Recordings")::

    time_s,acceleration_m_s2[,tachometer_v][,mesh_force_sp1_n..mesh_force_spN_n,
    mesh_force_rp1_n..mesh_force_rpN_n]

The reader also takes ``\\r\\n`` line ends (spreadsheets), ``\\r`` alone (classic Mac OS,
when the first line ends that way), a UTF-8 byte-order mark and any number of trailing blank
lines.

Printed precision (what a round trip keeps):

* ``time_s`` in fixed point with :data:`TIME_DECIMALS` = 12 decimals (1 ps). One hour at 1 MHz
  needs the times to be right to well under the 1e-6-of-a-step jitter the reader allows
  (1e-12 s); 12 decimals are also the most that keep ``3600.000000000000`` within the 15-16
  significant digits a float64 holds. Records longer than 2**53 ps (2.5 h) get the most decimals
  that still fit in 2**53 units, so the time stays exactly representable.
* every other column with :data:`VALUE_DIGITS` = 9 significant digits, trailing zeros dropped,
  fixed point for magnitudes 1e-4 .. 1e9 and ``d.ddde-5`` style otherwise (relative rounding
  error at most 5e-9 plus float64 rounding: far below any accelerometer's resolution; see
  :mod:`diagnostics.recordings._decimal_text` for the exact rule).

Side file
---------
``write_csv`` to a path also writes ``OUT.json`` beside ``OUT.csv`` (the contract's side file)
with ``scenario``, ``ground_truth``, ``sample_rate_hz``, ``start_time_s``, ``n_samples`` and
``columns``; ``read_csv`` of a path takes the scenario, ground truth and exact sample rate from
it when it describes the CSV it sits beside. Bytes and file objects have no side file: a CSV
written to one carries the samples only, and one read from one has no scenario.

Speed
-----
Rows are formatted and parsed by numba kernels over blocks of bytes (no Python loop per row or
cell; :mod:`diagnostics.recordings._decimal_text`). Cells the kernel does not take exactly
(more than 18 digits, ``+1``, ``.5``, blanks around a number, ``nan``) go to Python's ``float``
one by one: exact, only slower.

Memory
------
The reader takes the content in blocks of :data:`READ_BLOCK_BYTES` (a path from the file, bytes
in place): a survey counts the rows, refuses a line longer than a block and reads the first and
last times, so the sample rate (and a path's side file) is known before any row is parsed; the
rows are then parsed block by block into the output arrays, the time column checked per block
against the previous block's last row and dropped. :func:`read_csv` holds the samples and a few
blocks; :func:`iter_csv_segments` one piece and a few blocks, whatever the file's length.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from diagnostics.errors import RecordingError
from diagnostics.recordings._channels import QUOTE_CHARS, quoted
from diagnostics.recordings._decimal_text import (
    MODE_FIXED,
    MODE_G9,
    ROWS_BLANK,
    ROWS_FEW,
    ROWS_MANY,
    ROWS_OK,
    ROWS_SLOW_FULL,
    ROWS_TRUNCATED,
    TWO53,
    count_rows,
    format_numbers,
    parse_rows,
)
from diagnostics.recordings._pieces import PieceCutter, check_piece_size
from diagnostics.recordings.atomic import atomic_files
from diagnostics.recordings.recording import Recording, is_contract_column
from diagnostics.recordings.sources import Source, Target, buffer_of, describe, io_error, is_path

#: Decimals of ``time_s`` (fixed point), for records up to 2**53 ps (2.5 h).
TIME_DECIMALS = 12
#: Significant digits of every other column.
VALUE_DIGITS = 9
#: Relative time jitter the reader allows between consecutive rows, in sample steps.
TIME_JITTER = 1e-6
#: Rows formatted per kernel call when writing (bounds the text buffer to a few MB).
WRITE_BLOCK_ROWS = 1 << 16
#: Bytes read per block when reading (4 MiB): the reader holds two such buffers and the rows
#: of one block, and refuses a line longer than this (a row of a few numbers is < 1 kB).
READ_BLOCK_BYTES = 1 << 22
#: Longest cell handed to Python's ``float`` (longer is not a number a CSV writer prints).
_MAX_CELL_BYTES = 1024
_BLANK_BYTES = np.array([9, 10, 13, 32], dtype=np.uint8)

# ---------------------------------------------------------------------------------------------
# Columns
# ---------------------------------------------------------------------------------------------

def csv_columns(recording: Recording) -> list[str]:
    """The CSV header of ``recording``: ``time_s`` then :attr:`Recording.channels` names."""
    return ["time_s", *recording.channels]


def _expected_columns() -> str:
    return ("time_s, acceleration_m_s2, optionally tachometer_v, and optionally the mesh forces "
            "mesh_force_sp1_n ... mesh_force_spN_n, mesh_force_rp1_n ... mesh_force_rpN_n")


def _check_header(names: list[str], where: str) -> None:
    """Reject unknown, duplicate and missing columns, naming them and what is expected."""
    seen: set[str] = set()
    for i, name in enumerate(names, start=1):
        if name in seen:
            raise RecordingError(f"column {quoted(name)} appears twice in the header (column {i}); "
                                 f"expected columns: {_expected_columns()}", where)
        seen.add(name)
        if not is_contract_column(name):
            raise RecordingError(f"unknown column {quoted(name)} (column {i} of the header); "
                                 f"expected columns: {_expected_columns()}", where)
    for required in ("time_s", "acceleration_m_s2"):
        if required not in seen:
            # Every name is a contract column here (unknown ones were refused): short ones.
            listed = ", ".join(names[:12]) + (f" and {len(names) - 12} more"
                                              if len(names) > 12 else "")
            raise RecordingError(f"the header has no {required!r} column (it has {listed}); "
                                 f"expected columns: {_expected_columns()}", where)


def _mesh_key(name: str) -> str:
    """``"sp1"`` from the column name ``"mesh_force_sp1_n"``."""
    return name[len("mesh_force_"):-len("_n")]


# ---------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------

def side_file_path(path: str | os.PathLike[str]) -> Path:
    """The side file of a CSV recording: ``OUT.json`` beside ``OUT.csv`` (contract)."""
    return Path(path).with_suffix(".json")


def time_decimals(recording: Recording) -> int:
    """Decimals printed for ``time_s``: :data:`TIME_DECIMALS`, fewer when the times are so large
    that 10**decimals units would no longer fit in 2**53 (exact float64 integers)."""
    t_max = max(abs(recording.start_time_s),
                abs(recording.start_time_s + (recording.n_samples - 1) / recording.sample_rate_hz))
    if t_max * 10.0**TIME_DECIMALS < TWO53:
        return TIME_DECIMALS
    return max(0, int(math.floor(math.log10(TWO53 / t_max))))


def write_csv(recording: Recording, target: Target, *, side_file: bool = True,
              name: str | None = None) -> None:
    """Write a recording as CSV (contract, "Recordings"): atomically, with its side file, to a
    path; as it is, without a side file, to a binary file object.

    Parameters
    ----------
    recording : Recording
    target : str, path-like or binary file object
        The CSV file. For a path the side file is the same path with the extension ``.json``;
        a file object gets the CSV text only (written from its current position, not closed).
    side_file : bool
        Paths only: also write ``OUT.json`` with ``scenario``, ``ground_truth``,
        ``sample_rate_hz``, ``start_time_s``, ``n_samples`` and ``columns``. (Without it an
        existing ``OUT.json`` is left alone; :func:`read_csv` ignores one that does not describe
        the CSV.)
    name : str, optional
        What error messages call a file object (default: its ``name``, else
        ``"<file object>"``).

    Raises
    ------
    RecordingError
        If the file cannot be written. For a path nothing is left behind on any failure: both
        files are written to temporaries and renamed only when complete.

    Notes
    -----
    Precision: ``time_s`` with :func:`time_decimals` decimals (12 up to 2.5 h), the other columns
    with 9 significant digits; see the module docstring. Rows are formatted by a numba kernel in
    blocks of :data:`WRITE_BLOCK_ROWS`.
    """
    where = describe(target, name)
    columns = csv_columns(recording)
    decimals = time_decimals(recording)
    try:
        if not is_path(target):
            _write_text(target, recording, columns, decimals)  # type: ignore[arg-type]
            return
        targets = [Path(target)] + ([side_file_path(target)] if side_file else [])
        with atomic_files(*targets) as handles:
            _write_text(handles[0], recording, columns, decimals)
            if side_file:
                handles[1].write(_side_json(recording, columns, decimals).encode())
    except OSError as exc:
        raise io_error(exc, where, "write") from None


def _write_text(fh: BinaryIO, recording: Recording, columns: list[str], decimals: int) -> None:
    """The header row, then the data rows."""
    fh.write((",".join(columns) + "\n").encode())
    _write_rows(fh, recording, list(recording.channels.values()), decimals)


def _write_rows(fh: Any, recording: Recording, channels: list[np.ndarray], decimals: int) -> None:
    """Format and write the rows block by block: time (as :attr:`Recording.time_s` computes it,
    bit for bit) in fixed point, the channels with 9 significant digits."""
    n = recording.n_samples
    block = min(n, WRITE_BLOCK_ROWS)
    table = np.empty((block, 1 + len(channels)))
    modes = np.array([MODE_FIXED] + [MODE_G9] * len(channels), dtype=np.int64)
    text = np.empty(block * (21 + decimals + 17 * len(channels)), dtype=np.uint8)
    for first in range(0, n, block):
        count = min(block, n - first)
        rows = table[:count]
        rows[:, 0] = np.arange(first, first + count, dtype=np.float64) / recording.sample_rate_hz
        rows[:, 0] += recording.start_time_s
        for c, channel in enumerate(channels, start=1):
            rows[:, c] = channel[first:first + count]
        used = format_numbers(rows, modes, decimals, text, 0, 44, 10)
        fh.write(memoryview(text)[:used])


def _side_json(recording: Recording, columns: list[str], decimals: int) -> str:
    side = {
        "scenario": recording.scenario,
        "ground_truth": recording.ground_truth,
        "sample_rate_hz": recording.sample_rate_hz,
        "start_time_s": recording.start_time_s,
        "n_samples": recording.n_samples,
        "columns": columns,
        "time_decimals": decimals,
        "value_significant_digits": VALUE_DIGITS,
    }
    return json.dumps(side, indent=2, allow_nan=False) + "\n"


# ---------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------

def read_csv(source: Source, *, name: str | None = None) -> Recording:
    """Read a CSV recording (contract, "Recordings"), with its side file when it is a path.

    Parameters
    ----------
    source : str, path-like, bytes, bytearray, memoryview or binary file object
        The CSV file, its content, or a file object read from its current position to the end.
    name : str, optional
        What error messages and :attr:`Recording.source` call a source that is not a path
        (default: a file object's ``name``, else ``"<bytes>"`` / ``"<file object>"``).

    Returns
    -------
    Recording
        ``format="csv"``; sample rate from the time column (the side file's exact value when
        it agrees), start time = the first row's time. Read from bytes or a file object there
        is no side file, so no scenario or ground truth.

    Raises
    ------
    RecordingError
        Empty file, header only, unknown / duplicate / missing columns (named, with the expected
        ones), a non-numeric, NaN or infinite cell (row, file line and column), a line with too
        few or too many cells or longer than :data:`READ_BLOCK_BYTES`, a truncated last line, a
        carriage return inside a line, time not increasing or not uniform (row, the two times
        and the expected step), or a side file that does not parse or does not describe this
        CSV. The messages are the same for every kind of source; only the ``where`` they start
        with differs, and they quote at most 40 characters of a cell.

    Notes
    -----
    Consecutive times may differ from the step by :data:`TIME_JITTER` of a step plus one unit
    of the last printed decimal (printed rounding), plus float64 rounding of the times.

    Memory: a path is read in blocks of :data:`READ_BLOCK_BYTES` (twice: a survey that counts
    the rows and finds the last time, then the parse), so besides the samples themselves the
    reader holds a few blocks; the ``time_s`` column is checked block by block and not kept.
    Bytes are parsed in place; a file object is read whole first.
    """
    with csv_reader(source, name) as reader:
        channels = reader.empty_channels(reader.n_rows)
        rows = 0
        for first, block in reader.blocks():
            rows = first + block.shape[1]
            for i, column in enumerate(reader.value_columns):
                channels[i, first:rows] = block[column]
        reader.finish(rows)
        return reader.recording(channels[:, :rows], 0)


def iter_csv_segments(source: Source, max_samples: int, *,
                      name: str | None = None) -> Iterator[Recording]:
    """Consecutive pieces of a CSV recording, read block by block (:func:`read_csv`'s checks).

    Parameters
    ----------
    source : str, path-like, bytes, bytearray, memoryview or binary file object
    max_samples : int
        Samples per piece, at least 3; the last piece or two may be shorter (a piece has at
        least 2 samples: a remainder of 1 takes one sample from the piece before it).
    name : str, optional
        As for :func:`read_csv`.

    Yields
    ------
    Recording
        Pieces whose samples, concatenated, are those :func:`read_csv` returns; each with the
        whole record's sample rate, scenario and ground truth, and ``start_time_s`` the time of
        its first sample (``start + i / sample_rate_hz``).

    Raises
    ------
    RecordingError
        As :func:`read_csv`, when the iteration reaches the fault (the pieces before it have
        been yielded); the header, the side file and an over-long line before the first piece.
    """
    with csv_reader(source, name) as reader:
        pieces = PieceCutter(check_piece_size(max_samples, reader.where), reader.recording)
        rows = 0
        if reader.step is None:
            # The first or last time is not a number: no rate to give the pieces, and the file
            # is refused. Parse it through (bounded) to raise the error where it is.
            for first, block in reader.blocks():
                rows = first + block.shape[1]
            reader.finish(rows)
        for first, block in reader.blocks():
            yield from pieces.add(block[reader.value_columns])
            rows = first + block.shape[1]
        reader.finish(rows)
        yield from pieces.close()


@contextlib.contextmanager
def csv_reader(source: Source, name: str | None) -> Iterator[_CsvReader]:
    """A surveyed :class:`_CsvReader` over a source, its file closed on exit."""
    where = describe(source, name)
    try:
        if is_path(source):
            with open(source, "rb") as fh:  # type: ignore[arg-type]
                size = os.fstat(fh.fileno()).st_size
                yield _CsvReader(_FileBytes(fh, size), where, source)  # type: ignore[arg-type]
        else:
            view = buffer_of(source, where)  # type: ignore[arg-type]
            yield _CsvReader(_MemoryBytes(view), where, None)
    except OSError as exc:
        raise io_error(exc, where, "read") from None


class _FileBytes:
    """An open file's bytes, read at given offsets into caller's buffers."""

    def __init__(self, fh: BinaryIO, size: int) -> None:
        self.fh = fh
        self.size = size

    def read_into(self, out: np.ndarray, offset: int) -> int:
        self.fh.seek(offset)
        return self.fh.readinto(memoryview(out)) or 0  # type: ignore[attr-defined]

    def read_at(self, offset: int, n: int) -> bytes:
        self.fh.seek(offset)
        return self.fh.read(n)


class _MemoryBytes:
    """Bytes in memory, with the interface of :class:`_FileBytes`."""

    def __init__(self, view: memoryview) -> None:
        self.view = view
        self.size = len(view)

    def read_into(self, out: np.ndarray, offset: int) -> int:
        part = self.view[offset:offset + out.size]
        out[:len(part)] = np.frombuffer(part, dtype=np.uint8)
        return len(part)

    def read_at(self, offset: int, n: int) -> bytes:
        return bytes(self.view[offset:offset + n])


class _CsvReader:
    """One CSV file read in blocks: the survey on construction, then :meth:`blocks`.

    The survey reads the header, counts the data rows (lines with content), refuses a line
    longer than :data:`READ_BLOCK_BYTES`, reads the first and last rows' times and so knows
    the sample rate before the first block is parsed; a path's side file is read then too.
    """

    def __init__(self, content: _FileBytes | _MemoryBytes, where: str,
                 path: str | os.PathLike[str] | None) -> None:
        self.content = content
        self.where = where
        if content.size == 0:
            raise _empty_file(where)
        head = content.read_at(0, READ_BLOCK_BYTES + 1)
        header_end, self.cr_only = _first_line_end(memoryview(head))
        if header_end < 0 and content.size > READ_BLOCK_BYTES:
            raise _long_line_error(1, 0, head, where)
        self.line_end = 13 if self.cr_only else 10
        header = head[: header_end if header_end >= 0 else len(head)]
        self.names = [n.strip() for n in header.decode("utf-8", "replace").lstrip("\ufeff")
                      .rstrip("\r").split(",")]
        _check_header(self.names, where)
        self.time_column = self.names.index("time_s")
        self.value_columns = [i for i in range(len(self.names)) if i != self.time_column]
        self.data_start = header_end + 1 if header_end >= 0 else content.size
        self.n_rows = self._count_rows()
        first_lines = content.read_at(self.data_start, 8192)
        if self.cr_only:
            first_lines = first_lines.replace(b"\r", b"\n")
        self.resolution = _printed_resolution(first_lines.splitlines()[:64], self.time_column)
        self.step: float | None = None
        self.t_bounds = (0.0, 0.0)
        self.rate = math.nan
        self.side: dict[str, Any] = {}
        if self.n_rows >= 2:
            t_first = _time_cell(first_lines.lstrip(b" \t\r\n"), self.time_column)
            t_last = _time_cell(self._last_line(), self.time_column)
            if t_first is not None and t_last is not None and t_last > t_first:
                self.t_bounds = (t_first, t_last)
                self.step = (t_last - t_first) / (self.n_rows - 1)
                self.rate = 1.0 / self.step
                if path is not None:
                    self.side = _read_side_file(path, self.names, self.n_rows, self.rate)
                    if self.side.get("sample_rate_hz") is not None:
                        self.rate = float(self.side["sample_rate_hz"])
        self.prev_time: float | None = None
        self.off_mean: RecordingError | None = None  # a block off the mean step, no gap in it

    # --- survey ---------------------------------------------------------------------------

    def _count_rows(self) -> int:
        buf = np.empty(READ_BLOCK_BYTES, dtype=np.uint8)
        rows = lines = line_len = 0
        content = False
        offset = self.data_start
        while offset < self.content.size:
            got = self.content.read_into(buf, offset)
            if got == 0:
                break
            r, n, content, line_len, over = count_rows(buf[:got], self.line_end, content,
                                                       line_len, READ_BLOCK_BYTES)
            rows += r
            lines += n
            if over >= 0:
                start = offset + over + 1 - line_len
                raise _long_line_error(lines + 2, start,
                                       self.content.read_at(start, 4 * QUOTE_CHARS), self.where)
            offset += got
        return rows + (1 if content else 0)

    def _last_line(self) -> bytes:
        """The last line with content (blanks stripped), from the file's last block."""
        start = max(self.data_start, self.content.size - READ_BLOCK_BYTES)
        tail = self.content.read_at(start, self.content.size - start).rstrip(b" \t\r\n")
        if self.cr_only:
            tail = tail.replace(b"\r", b"\n")
        return tail[tail.rfind(b"\n") + 1:]

    # --- parse ----------------------------------------------------------------------------

    def empty_channels(self, n: int) -> np.ndarray:
        """A (value column, row) array for ``n`` rows."""
        return np.empty((len(self.value_columns), n))

    def blocks(self) -> Iterator[tuple[int, np.ndarray]]:
        """(first row, (column, row) array) of consecutive blocks of whole lines, each
        checked: cells, line structure and the time column against the previous block's."""
        size = self.content.size
        buf = np.empty(2 * READ_BLOCK_BYTES, dtype=np.uint8)
        ncols = len(self.names)
        slow = np.empty((4096 + ncols, 4), dtype=np.int64)
        carry = 0
        offset = self.data_start
        row = 0
        blank_at: int | None = None  # row index at which blank lines ended the last block
        while carry or offset < size:
            got = self.content.read_into(buf[carry:carry + READ_BLOCK_BYTES], offset)
            if self.cr_only:
                part = buf[carry:carry + got]
                part[part == 13] = 10
            offset += got
            total = carry + got
            at_eof = offset >= size or got == 0
            cut = total if at_eof else _after_last_line_end(buf[:total])
            if cut == 0:  # the survey refused such a line: the file grew since
                raise _long_line_error(row + 2, offset - total, bytes(buf[:4 * QUOTE_CHARS]),
                                       self.where)
            block = buf[:cut]
            n_lines = int(np.count_nonzero(block == 10))
            out = np.empty((ncols, n_lines + 1))
            rows = self._parse(block, out, row, slow, at_eof)
            if blank_at is not None and (rows or not _blank(block)):
                raise _structure_error(ROWS_BLANK, blank_at, 0, ncols, self.where)
            if rows:
                self._check_time(out[self.time_column, :rows], row)
                yield row, out[:, :rows]
            if rows < n_lines and blank_at is None:
                blank_at = row + rows
            row += rows
            carry = total - cut
            if carry:
                buf[:carry] = buf[cut:total].copy()
            if at_eof:
                break

    def _parse(self, block: np.ndarray, out: np.ndarray, first_row: int, slow: np.ndarray,
               at_eof: bool) -> int:
        """Parse one block's rows into ``out``; the number of rows."""
        row = 0
        pos = 0
        while True:
            status, pos, row, col, n_slow = parse_rows(block, pos, row, len(self.names),
                                                        out.reshape(-1), slow)
            self._resolve_slow_cells(block, slow[:n_slow], out, first_row, at_eof)
            if status == ROWS_SLOW_FULL:
                continue
            if status != ROWS_OK:
                raise _structure_error(status, first_row + row, col, len(self.names),
                                       self.where)
            return row

    def _resolve_slow_cells(self, buf: np.ndarray, cells: np.ndarray, out: np.ndarray,
                            first_row: int, at_eof: bool) -> None:
        """Convert the cells the kernel left to Python, raising on the first that is not a
        finite number (a cell longer than :data:`_MAX_CELL_BYTES` is none)."""
        for row, col, start, stop in cells.tolist():
            raw = bytes(buf[start:min(stop, start + _MAX_CELL_BYTES + 1)])
            text = raw.decode("utf-8", "replace").strip()
            value = None
            if stop - start <= _MAX_CELL_BYTES:
                try:
                    value = float(text)
                except ValueError:
                    value = None
            if value is None or not math.isfinite(value):
                raise _cell_error(text, value, first_row + row, col, self.names,
                                  at_eof and stop == buf.size, self.where, stop - start)
            out[col, row] = value

    def _check_time(self, time: np.ndarray, first_row: int) -> None:
        """Time increases, in uniform steps (the whole record's mean step), within this block
        and from the previous block's last row."""
        prev = self.prev_time
        self.prev_time = float(time[-1])
        if prev is not None:
            time = np.concatenate([[prev], time])
            first_row -= 1
        if time.size < 2:
            return
        dt = np.diff(time)
        step = self.step if self.step is not None else float(np.median(dt))
        back = np.flatnonzero(dt <= 0)
        if back.size:
            i = int(back[0]) + 1
            raise RecordingError(f"time is not increasing at row {first_row + i + 1} (line "
                                 f"{first_row + i + 2}): {float(time[i - 1])!r} s then "
                                 f"{float(time[i])!r} s; expected a step of {abs(step):.9g} s",
                                 self.where)
        if self.step is None:
            return  # the first or last time does not parse: that cell's error will come
        tol = _time_tolerance(self.t_bounds, step, self.resolution)
        off = np.abs(dt - step) > tol
        if not off.any():
            return
        # The mean step hides where a gap is: locate it against the typical (median) step. A
        # block that is uniform in itself but off the mean has its fault elsewhere (a gap in
        # a later block, which skews the mean): its error waits for the end of the file.
        typical = float(np.median(dt))
        bad = np.flatnonzero(np.abs(dt - typical)
                             > _time_tolerance(self.t_bounds, typical, self.resolution))
        i = int(bad[0]) + 1 if bad.size else int(np.argmax(off)) + 1
        error = RecordingError(f"time is not uniform at row {first_row + i + 1} (line "
                               f"{first_row + i + 2}): {float(time[i - 1])!r} s then "
                               f"{float(time[i])!r} s, a step of {time[i] - time[i - 1]:.9g} "
                               f"s; expected {typical:.9g} s (within {tol:.3g} s)", self.where)
        if bad.size:
            raise error
        if self.off_mean is None:
            self.off_mean = error

    def finish(self, rows: int) -> None:
        """After the last block: refuse a record of fewer than 2 rows, or one that changed."""
        if rows == 0:
            raise RecordingError("the file has a header row but no data rows", self.where)
        if rows == 1:
            raise RecordingError("the file has only one data row; a record needs at least 2 "
                                 "samples to have a sample rate", self.where)
        if rows != self.n_rows or self.step is None:
            raise RecordingError(f"the file changed while it was read ({self.n_rows} rows "
                                 f"counted, {rows} parsed); read it again", self.where)
        if self.off_mean is not None:
            raise self.off_mean

    def recording(self, channels: np.ndarray, first: int) -> Recording:
        """The record (or piece, from sample ``first``) of parsed value columns."""
        by_name = {}
        for name, values in zip([self.names[i] for i in self.value_columns], channels,
                                strict=True):
            values.flags.writeable = False
            by_name[name] = values
        forces = {_mesh_key(name): values for name, values in by_name.items()
                  if name.startswith("mesh_force_")}
        start = self.t_bounds[0] if first == 0 else self.t_bounds[0] + first / self.rate
        return Recording(
            sample_rate_hz=self.rate,
            start_time_s=start,
            acceleration_m_s2=by_name["acceleration_m_s2"],
            tachometer_v=by_name.get("tachometer_v"),
            mesh_forces_n=forces,
            scenario=self.side.get("scenario"),
            ground_truth=self.side.get("ground_truth"),
            source=self.where,
            format="csv",
        )


def _after_last_line_end(buf: np.ndarray) -> int:
    """The index after the last LF in ``buf`` (0 if none), searched from the end."""
    stop = buf.size
    width = 4096
    while stop > 0:
        lo = max(0, stop - width)
        ends = np.flatnonzero(buf[lo:stop] == 10)
        if ends.size:
            return lo + int(ends[-1]) + 1
        stop = lo
        width *= 8
    return 0


def _blank(block: np.ndarray) -> bool:
    """Whether a block holds only blanks and line ends."""
    return bool(np.isin(block, _BLANK_BYTES).all())


def _time_cell(line: bytes, column: int) -> float | None:
    """The time cell of a data line, or None when it is not a finite number."""
    line = line.split(b"\n")[0].split(b"\r")[0]
    cells = line.split(b",")
    if len(cells) <= column or len(cells[column]) > _MAX_CELL_BYTES:
        return None
    try:
        value = float(cells[column])
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _long_line_error(line: int, start: int, head: bytes, where: str) -> RecordingError:
    text = head[:QUOTE_CHARS].decode("utf-8", "replace")
    return RecordingError(f"line {line} (from byte {start}) is longer than {READ_BLOCK_BYTES} "
                          f"bytes; it starts {quoted(text)}. A CSV row of a few numbers is "
                          "well under a kilobyte: the file is corrupt, or not a CSV recording",
                          where)


def _empty_file(where: str) -> RecordingError:
    return RecordingError("the file is empty; a CSV recording needs a header row "
                          f"({_expected_columns()}) and one row per sample", where)


def _first_line_end(data: memoryview) -> tuple[int, bool]:
    """(index of the LF that ends the header, or of its lone CR; -1 without any line end;
    whether lines end with a lone CR)."""
    head = bytes(data)
    ends = [i for i in (head.find(b"\n"), head.find(b"\r")) if 0 <= i < len(head)]
    if not ends:
        return -1, False
    end = min(ends)
    if head[end] == 13 and head[end + 1:end + 2] == b"\n":  # CRLF: the row starts after the LF
        return end + 1, False
    return end, head[end] == 13


def _where_cell(row: int, col: int, names: list[str]) -> str:
    return f"row {row + 1} (line {row + 2}), column {col + 1} ({names[col]})"


def _cell_error(text: str, value: float | None, row: int, col: int, names: list[str],
                at_end: bool, where: str, n_bytes: int) -> RecordingError:
    """The error of a cell that is not a finite number; at most :data:`QUOTE_CHARS` of it
    quoted (``n_bytes``: its length in the file)."""
    place = _where_cell(row, col, names)
    shown = repr(text[:QUOTE_CHARS]) if n_bytes <= QUOTE_CHARS and len(text) <= QUOTE_CHARS \
        else f"{text[:QUOTE_CHARS]!r}... ({n_bytes} bytes)"
    if value is not None and math.isnan(value):
        return RecordingError(f"{place} is NaN; every sample must be a finite number", where)
    if value is not None:
        return RecordingError(f"{place} is infinite ({shown}); every sample must be a finite "
                              "number", where)
    what = "is empty" if not text else f"is not a number: {shown}"
    hint = "; the last line has no line end, so the file may be truncated" if at_end else ""
    return RecordingError(f"{place} {what}{hint}", where)


def _structure_error(status: int, row: int, cells: int, ncols: int,
                     where: str) -> RecordingError:
    line = f"line {row + 2} (row {row + 1})"
    if status == ROWS_TRUNCATED:
        return RecordingError(f"the last line, line {row + 2} (row {row + 1}), is truncated: it "
                              f"ends after {cells} of {ncols} columns without a line end", where)
    if status == ROWS_FEW:
        return RecordingError(f"{line} has {cells} cells; the header names {ncols} columns",
                              where)
    if status == ROWS_MANY:
        return RecordingError(f"{line} has more than {ncols} cells; the header names {ncols} "
                              "columns", where)
    if status == ROWS_BLANK:
        return RecordingError(f"line {row + 2} is empty; blank lines are allowed only at the "
                              "end of the file", where)
    return RecordingError(f"{line} has a carriage return inside it; lines must end with \\n or "
                          "\\r\\n (or, from the first line on, with \\r alone)", where)


def _time_tolerance(bounds: tuple[float, float], step: float, resolution: float) -> float:
    """Allowed |dt - step|, s: jitter, printed resolution and float64 rounding of the times
    (``bounds``: the first and last), at most half a step (so that a missing or repeated
    sample is always caught)."""
    tol = TIME_JITTER * step + 1.01 * resolution \
        + 8 * np.finfo(float).eps * max(abs(bounds[0]), abs(bounds[1]))
    return min(tol, 0.5 * step)


def _printed_resolution(lines: list[bytes], column: int) -> float:
    """Rounding unit of the printed times, s, judged from the first data lines.

    Times printed in fixed point with D decimals on every line (as ``write_csv`` does, or a
    logger's ``%.6f``) are rounded to 10**-D, so consecutive steps can differ by 10**-D. Times
    whose decimals vary (shortest round-trip printing) or use exponents carry full float64
    precision: 0.
    """
    decimals = set()
    for line in lines:
        cells = line.split(b",")
        if len(cells) <= column:
            continue
        cell = cells[column].strip()
        if b"e" in cell or b"E" in cell:
            return 0.0
        decimals.add(len(cell) - cell.index(b".") - 1 if b"." in cell else 0)
    return 10.0 ** -decimals.pop() if len(decimals) == 1 else 0.0


def _read_side_file(path: str | os.PathLike[str], names: list[str], n_samples: int,
                    rate: float) -> dict[str, Any]:
    """The side file's content when it describes this CSV; ``{}`` when there is none."""
    side_path = side_file_path(path)
    if not side_path.is_file():
        return {}
    where = str(side_path)
    try:
        side = json.loads(side_path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise io_error(exc, side_path, "read") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RecordingError(f"the side file of {Path(path).name} is not valid JSON ({exc}); "
                             "fix or delete it", where) from None
    if not isinstance(side, dict):
        raise RecordingError("the side file must hold a JSON object with 'scenario' and "
                             "'ground_truth'", where)
    stale = _stale_reason(side, names, n_samples, rate)
    if stale:
        raise RecordingError(f"the side file does not describe {Path(path).name}: {stale}; "
                             "regenerate or delete it", where)
    for key in ("scenario", "ground_truth"):
        if side.get(key) is not None and not isinstance(side[key], dict):
            raise RecordingError(f"'{key}' in the side file must be a JSON object or null", where)
    return side


def _cut(value: object) -> str:
    """``str(value)`` cut to 2 x :data:`QUOTE_CHARS` characters (a side file may hold anything)."""
    text = str(value)
    return text if len(text) <= 2 * QUOTE_CHARS else text[:2 * QUOTE_CHARS] + "..."


def _stale_reason(side: dict[str, Any], names: list[str], n_samples: int,
                  rate: float) -> str | None:
    if "columns" in side and side["columns"] != names:
        return (f"it lists columns {_cut(side['columns'])} but the CSV has "
                f"{_cut(names)}")
    if "n_samples" in side and side["n_samples"] != n_samples:
        return f"it says {_cut(side['n_samples'])} samples but the CSV has {n_samples} rows"
    side_rate = side.get("sample_rate_hz")
    if side_rate is not None:
        if not isinstance(side_rate, int | float) or not abs(side_rate - rate) <= 1e-6 * rate:
            return f"it says {_cut(repr(side_rate))} Hz but the time column gives {rate:.9g} Hz"
    return None
