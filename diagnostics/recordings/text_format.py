"""Delimited-text recordings other than the contract's CSV: any delimiter, header or none.

The delimiter is the first of ``,`` ``;`` tab that splits the first data line, else runs of
blanks. A first line with a cell that is not a number is the header (column names); without one
the columns are numbered 0, 1, ... Lines starting with ``#`` or ``%`` before the data are
comments. With a semicolon delimiter a decimal comma (``1,5``) is read as ``1.5``.

A column is the time when its name is ``t`` or starts with ``time`` (any case; a name saying
``ms``, e.g. ``Time [ms]`` or ``time_ms``, is milliseconds), or, without a header, when the
first of several columns rises in uniform steps. The rate comes from the time
(:func:`~diagnostics.recordings._channels.rate_from_time`: a step that looks like milliseconds
is named in the error), else from ``sample_rate_hz``. Every other column is a candidate channel.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from diagnostics.errors import RecordingError
from diagnostics.recordings._channels import (
    QUOTE_CHARS,
    ReadOptions,
    StepStats,
    build,
    choose_channels,
    given_rate,
    piece_of_choice,
    quoted,
    rate_from_steps,
)
from diagnostics.recordings._pieces import PieceCutter
from diagnostics.recordings.recording import Recording
from diagnostics.recordings.sources import SNIFF_BYTES, Source, buffer_of, describe, is_path

_BOM = "\ufeff"
#: Bytes read per block from a path (4 MiB); a longer line is refused.
READ_BLOCK_BYTES = 1 << 22
_TIME_NAME = re.compile(r"^\s*(t|time.*)\s*$", re.IGNORECASE)


def looks_like_text(head: bytes) -> bool:
    """Whether the first bytes of a file are text a delimited-number file can hold (ASCII
    printable, blanks and line ends; a UTF-8 byte-order mark first)."""
    head = bytes(head).removeprefix(b"\xef\xbb\xbf")
    if not head:
        return False
    try:
        # A multi-byte character may be cut at the end of the head.
        text = head[:SNIFF_BYTES].decode("utf-8", errors="ignore" if len(head) > 4 else "strict")
    except UnicodeDecodeError:
        return False
    if len(text.encode()) < len(head[:SNIFF_BYTES]) - 3:
        return False  # undecodable bytes before the end
    return all(ch >= " " or ch in "\t\n\r" for ch in text)


#: Header lines a delimited-number file may start with before its first row of numbers.
HEADER_LINES = 8


def looks_like_numbers(head: bytes) -> bool:
    """Whether the first bytes of a file hold a row of delimited numbers within their first
    :data:`HEADER_LINES` + 1 non-blank lines: text a delimited-number file can be (prose, or
    filler bytes, is text but no recording). Lenient on purpose, a sniff and not the reader:
    a row's cells are split at any of ``,`` ``;`` tab and blanks."""
    if not looks_like_text(head):
        return False
    lines = bytes(head).decode("utf-8", "ignore").splitlines()
    if len(head) >= SNIFF_BYTES:
        lines = lines[:-1]          # the head may end inside its last line
    for line in [ln for ln in lines if ln.strip()][:HEADER_LINES + 1]:
        cells = [c for c in re.split(r"[,;\t ]+", line.strip()) if c]
        try:
            [float(c) for c in cells]
        except ValueError:
            continue
        return bool(cells)
    return False


def read_text(source: Source, *, name: str | None = None,
              options: ReadOptions | None = None) -> Recording:
    """Read a recording from a delimited text file.

    Parameters
    ----------
    source : path, bytes or binary file object
    name : str, optional
        What messages call a source that is not a path.
    options : ReadOptions, optional
        ``channel`` is a column name (header) or 0-based index among the candidate columns.

    Raises
    ------
    RecordingError
        Not UTF-8 text, rows with another number of cells, a cell that is not a number (line,
        column, the cell quoted to 40 characters), a line longer than
        :data:`READ_BLOCK_BYTES`, NaN or infinite samples, several candidate columns without a
        choice (listed), no sample rate, time that is not uniform or looks like milliseconds.

    Notes
    -----
    A path is read in blocks of :data:`READ_BLOCK_BYTES`, twice (a survey that checks every
    row and gathers the time column's steps, then the parse into the one array of samples);
    bytes and file objects are decoded whole.
    """
    options = options or ReadOptions()
    where = describe(source, name)
    label = None if is_path(source) else where
    source = _rereadable(source, where)
    layout = _survey(source, where)
    values = np.empty((layout.n_rows, len(layout.names)), dtype=np.float64)
    filled = 0
    for first, block in _rows(source, layout, where):
        values[first:first + block.shape[0]] = block
        filled = first + block.shape[0]
    if filled != layout.n_rows:
        raise RecordingError(f"the file changed while it was read ({layout.n_rows} rows "
                             f"counted, {filled} read); read it again once it is complete",
                             where)
    time_col, rate, start_s = layout.clock(options, where)
    channels = {n: values[:, i] for i, n in enumerate(layout.names) if i != time_col}
    return build(where, "text", rate, channels, options, what="column", label=label,
                 row_offset=layout.row_offset, start_time_s=start_s)


def iter_text_segments(source: Source, max_samples: int, *, name: str | None = None,
                       options: ReadOptions | None = None) -> Iterator[Recording]:
    """Consecutive pieces of a delimited text recording (:func:`read_text`'s checks and
    messages): a survey of the whole file first (every row's cells, the time's steps), then
    the rows again, block by block, cut into pieces."""
    options = options or ReadOptions()
    where = describe(source, name)
    label = None if is_path(source) else where
    source = _rereadable(source, where)
    layout = _survey(source, where)
    time_col, rate, start_s = layout.clock(options, where)
    names = [n for i, n in enumerate(layout.names) if i != time_col]
    sizes = {n: layout.n_rows for n in names}
    choice = choose_channels(where, rate, sizes, options, what="column")
    picked = [layout.names.index(choice.accel)]
    if choice.tach is not None:
        picked.append(layout.names.index(choice.tach))

    def make(columns: np.ndarray, first: int) -> Recording:
        return piece_of_choice(where, "text", choice, columns[0],
                               columns[1] if choice.tach is not None else None, first,
                               what="column", label=label, row_offset=layout.row_offset,
                               start_time_s=start_s)

    cutter = PieceCutter(max_samples, make)
    for _, block in _rows(source, layout, where):
        yield from cutter.add(block[:, picked].T)
    yield from cutter.close()


@dataclass
class _Layout:
    """What the survey of a text file found: its columns, rows and the time's steps."""

    names: list[str]
    header: bool
    delimiter: str | None
    data_start: int  # 0-based index of the first line after the header
    n_rows: int = 0
    time_col: int | None = None  # by name (header), or the first column to test (no header)
    steps: StepStats = field(default_factory=StepStats)

    @property
    def row_offset(self) -> int:
        """Line number (1-based) of the first row, as the messages count rows."""
        return 0 if not self.n_rows else self.data_start + 1

    def clock(self, options: ReadOptions, where: str) -> tuple[int | None, float | None, float]:
        """(time column or None, rate or None, start time s)."""
        time_col = self.time_col
        if time_col is not None and not self.header and not (
                len(self.names) >= 2 and self.n_rows >= 3 and self.steps.uniform(0.01)):
            time_col = None  # the first column does not rise in uniform steps: a channel
        rate = given_rate(options, where)
        if time_col is None:
            return None, rate, 0.0
        rate = rate_from_steps(self.steps, self.names[time_col], rate, where)
        # The time's unit (s or ms) is what makes its mean step one sample period.
        start_s = self.steps.first * (self.n_rows - 1) / (
            (self.steps.last - self.steps.first) * rate)
        return time_col, rate, start_s


def text_length(source: Source, *, name: str | None = None,
                options: ReadOptions | None = None) -> tuple[int, float | None, bool]:
    """(rows, rate or None, exact) of a text file from its first :data:`_HEAD_BYTES`: the
    rows they hold, scaled by the file's size (exact when that is the whole file); the rate
    given, else the one the time column of those rows shows, else None."""
    options = options or ReadOptions()
    where = describe(source, name)
    if is_path(source):
        try:
            with open(source, "rb") as fh:  # type: ignore[arg-type]
                head = fh.read(_HEAD_BYTES)
                size = os.fstat(fh.fileno()).st_size
        except OSError as exc:
            from diagnostics.recordings.sources import io_error

            raise io_error(exc, where, "read") from None
    else:
        data = buffer_of(source, where)  # type: ignore[arg-type]
        head, size = bytes(data[:_HEAD_BYTES]), len(data)
    exact = size <= len(head)
    if not exact:
        cut = head.rfind(b"\n") + 1 or head.rfind(b"\r", 0, len(head) - 1) + 1
        head = head[:cut] if cut else head
    layout = _survey(head, where)
    n_rows = layout.n_rows if exact else round(layout.n_rows * size / max(len(head), 1))
    try:
        _, rate, _ = layout.clock(options, where)
    except RecordingError:
        rate = None  # the first rows do not settle it; the whole read will say why
    return n_rows, rate, exact


#: Bytes :func:`text_length` reads.
_HEAD_BYTES = 1 << 16


def _rereadable(source: Source, where: str) -> Source:
    """A source that can be read twice (the survey, then the parse): a path as it is, and the
    content of bytes or a file object (read once, from its current position)."""
    return source if is_path(source) else bytes(buffer_of(source, where))  # type: ignore[arg-type]


def _survey(source: Source, where: str) -> _Layout:
    """Find the header and delimiter, check every row (cells, numbers) and gather the time
    column's steps, block by block."""
    layout: _Layout | None = None
    for _, block in _rows(source, None, where, survey=True):
        if isinstance(block, _Layout):
            layout = block
            continue
        assert layout is not None
        layout.n_rows += block.shape[0]
        if layout.time_col is not None:
            layout.steps.add(block[:, layout.time_col])
    if layout is None:
        raise RecordingError("the file holds no data lines", where)
    return layout


def _rows(source: Source, layout: _Layout | None, where: str, *,
          survey: bool = False) -> Iterator[tuple[int, Any]]:
    """(first row, (row, column) array) of consecutive blocks of the file's data rows.

    With ``survey`` the first item is the :class:`_Layout` found from the first data line
    (``layout`` is then None).
    """
    row = 0
    for line_no, lines in _line_blocks(source, where):
        start = 0
        if layout is None:
            first = 0
            while first < len(lines) and (not lines[first].strip()
                                          or lines[first].lstrip()[:1] in "#%"):
                first += 1
            if first == len(lines):
                continue  # comments and blank lines only, so far
            layout = _first_line(lines[first], line_no - 1 + first)
            if survey:
                yield 0, layout
            start = first + 1 if layout.header else first
        elif line_no - 1 < layout.data_start:
            start = layout.data_start - (line_no - 1)
        block = _parse_lines(lines, start, line_no, layout, where)
        yield row, block
        row += block.shape[0]


def _first_line(line: str, index: int) -> _Layout:
    """The layout the first data line (0-based line ``index``) gives."""
    delimiter = _delimiter(line)
    cells = _split(line, delimiter)
    header = not all(_number(c, delimiter) is not None for c in cells)
    names = [c.strip().strip('"') for c in cells] if header else [str(i) for i in
                                                                    range(len(cells))]
    time_col: int | None = None
    if header:
        time_col = next((i for i, n in enumerate(names) if _TIME_NAME.match(n)), None)
    elif len(names) >= 2:
        time_col = 0
    return _Layout(names, header, delimiter, index + 1 if header else index, time_col=time_col)


def _parse_lines(lines: list[str], start: int, line_no: int, layout: _Layout,
                 where: str) -> np.ndarray:
    """The numbers of the non-blank lines ``lines[start:]`` (``lines[0]`` is file line
    ``line_no``), checked: as many cells as the header, every cell a number."""
    names, delimiter = layout.names, layout.delimiter
    kept = [i for i in range(start, len(lines)) if lines[i].strip()]
    fast = _loadtxt([lines[i] for i in kept], delimiter, len(names))
    if fast is not None:
        return fast
    values = np.empty((len(kept), len(names)), dtype=np.float64)
    for r, i in enumerate(kept):
        row = _split(lines[i], delimiter)
        if len(row) != len(names):
            raise RecordingError(f"line {line_no + i} has {len(row)} cells, "
                                 f"the {'header' if layout.header else 'first line'} has "
                                 f"{len(names)}", where)
        for c, cell in enumerate(row):
            value = _number(cell, delimiter)
            if value is None:
                raise RecordingError(f"column {quoted(names[c])}, line {line_no + i}: "
                                     f"{quoted(cell.strip())} is not a number", where)
            values[r, c] = value
    return values


def _loadtxt(rows: list[str], delimiter: str | None, ncols: int) -> np.ndarray | None:
    """The rows parsed by numpy's C reader (:func:`numpy.loadtxt`, 10 times Python's loop),
    or None when it refuses them or disagrees on their shape: the caller's cell-by-cell loop
    then finds the fault and names it (or takes what ``float`` takes and numpy does not)."""
    if not rows:
        return np.empty((0, ncols))
    if delimiter == ";":
        rows = [row.replace(",", ".") for row in rows]  # a decimal comma, as _number reads it
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            values = np.loadtxt(rows, delimiter=delimiter, comments=None, ndmin=2,
                                dtype=np.float64)
    except (ValueError, Warning):
        return None
    return values if values.shape == (len(rows), ncols) else None


def _line_blocks(source: Source, where: str) -> Iterator[tuple[int, list[str]]]:
    """(file line number of the first line, lines) of consecutive blocks of whole lines.

    A path is read :data:`READ_BLOCK_BYTES` at a time and cut after a line end, so that the
    blocks' lines are the file's ``str.splitlines()``; other sources are one block.
    """
    if not is_path(source):
        yield 1, _decoded(bytes(buffer_of(source, where)), 0, where).splitlines()  # type: ignore[arg-type]
        return
    try:
        with open(source, "rb") as fh:  # type: ignore[arg-type]
            carry = b""
            offset = 0  # file offset of carry[0]
            line_no = 1
            while True:
                chunk = fh.read(READ_BLOCK_BYTES)
                data = carry + chunk
                if not data:
                    return
                cut = len(data)
                if chunk:
                    cut = data.rfind(b"\n") + 1 or data.rfind(b"\r", 0, len(data) - 1) + 1
                    if cut == 0:
                        if len(data) > READ_BLOCK_BYTES:
                            raise _long_line(line_no, offset, data, where)
                        carry = data
                        continue
                lines = _decoded(data[:cut], offset, where).splitlines()
                yield line_no, lines
                line_no += len(lines)
                offset += cut
                carry = data[cut:]
                if not chunk:
                    return
    except OSError as exc:
        from diagnostics.recordings.sources import io_error

        raise io_error(exc, where, "read") from None


def _long_line(line_no: int, offset: int, data: bytes, where: str) -> RecordingError:
    text = data[:QUOTE_CHARS].decode("utf-8", "replace")
    return RecordingError(f"line {line_no} (from byte {offset}) is longer than "
                          f"{READ_BLOCK_BYTES} bytes; it starts {quoted(text)}. A row of a few "
                          "numbers is well under a kilobyte: the file is corrupt, or not a "
                          "delimited text recording", where)


def _decoded(data: bytes, offset: int, where: str) -> str:
    """UTF-8 text of the bytes at file ``offset`` (a byte-order mark dropped at offset 0)."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RecordingError(f"not UTF-8 text: byte {data[exc.start]:#04x} at offset "
                             f"{offset + exc.start}", where) from None
    return text.removeprefix(_BOM) if offset == 0 else text


def _delimiter(line: str) -> str | None:
    for d in (",", ";", "\t"):
        if d in line:
            return d
    return None


def _split(line: str, delimiter: str | None) -> list[str]:
    return line.split(delimiter) if delimiter else line.split()


def _number(cell: str, delimiter: str | None) -> float | None:
    text = cell.strip()
    if delimiter == ";":
        text = text.replace(",", ".")
    try:
        return float(text)
    except ValueError:
        return None
