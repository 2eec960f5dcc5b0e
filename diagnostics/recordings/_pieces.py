"""Cutting a record into consecutive pieces of a bounded number of samples.

Every segmented reader (:mod:`diagnostics.recordings.segments`) cuts the same way, so the pieces
of a file are the same whatever reads it: pieces of ``max_samples`` samples, the last one or two
shorter. A :class:`~diagnostics.recordings.recording.Recording` has at least 2 samples, so a
remainder of one sample takes one from the piece before it (``max_samples - 1`` and 2).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from diagnostics.errors import RecordingError
from diagnostics.recordings.recording import Recording

#: A piece's maker: (channels as a (channel, sample) array, index of its first sample) -> piece.
MakePiece = Callable[[np.ndarray, int], Recording]


def check_piece_size(max_samples: object, where: str) -> int:
    """``max_samples`` as an int of at least 3 (a piece has >= 2 samples, and a remainder of
    one must be able to borrow one).

    Raises
    ------
    RecordingError
        Anything else (``supply="max_samples"``).
    """
    if isinstance(max_samples, bool) or not isinstance(max_samples, int | np.integer) \
            or max_samples < 3:
        shown = repr(max_samples) if len(repr(max_samples)) <= 40 else repr(max_samples)[:40]
        raise RecordingError(f"max_samples must be an integer of at least 3 (given {shown})",
                             where, supply="max_samples")
    return int(max_samples)


def piece_bounds(n_samples: int, max_samples: int) -> list[tuple[int, int]]:
    """(first, stop) sample indices of the pieces of an ``n_samples`` record (see the module
    docstring for the rule)."""
    bounds = []
    first = 0
    while n_samples - first >= max_samples + 2:
        bounds.append((first, first + max_samples))
        first += max_samples
    if n_samples - first > max_samples:
        bounds.append((first, n_samples - 2))
        first = n_samples - 2
    if n_samples > first:
        bounds.append((first, n_samples))
    return bounds


def piece_of(record: Recording, first: int, stop: int) -> Recording:
    """Samples ``first:stop`` of ``record`` as a record of their own (views, no copy), starting
    at ``start_time_s + first / sample_rate_hz``, with the record's metadata."""
    start = record.start_time_s if first == 0 else \
        record.start_time_s + first / record.sample_rate_hz
    tach = None if record.tachometer_v is None else record.tachometer_v[first:stop]
    return Recording(record.sample_rate_hz, start, record.acceleration_m_s2[first:stop], tach,
                     {k: v[first:stop] for k, v in record.mesh_forces_n.items()},
                     record.scenario, record.ground_truth, record.source, record.format)


def sliced(record: Recording, max_samples: int) -> Iterator[Recording]:
    """The pieces of a record already in memory (for the readers that read a file whole)."""
    for first, stop in piece_bounds(record.n_samples, max_samples):
        yield piece_of(record, first, stop)


class PieceCutter:
    """Cuts a stream of (channel, sample) blocks into pieces, as :func:`piece_bounds` does.

    Parameters
    ----------
    max_samples : int
        Samples per piece (>= 3).
    make : callable
        ``make(channels, first_sample)``: the :class:`Recording` of a (channel, sample) array
        whose first sample is sample ``first_sample`` of the record.

    Notes
    -----
    A piece is cut only once at least 2 samples follow it. The cutter holds at most
    ``max_samples + 1`` samples besides the block being added, as views of the blocks given:
    the caller must not change a block after adding it. Each piece gets arrays of its own.
    """

    def __init__(self, max_samples: int, make: MakePiece) -> None:
        self.max_samples = max_samples
        self.make = make
        self.pending: list[np.ndarray] = []
        self.n_pending = 0
        self.first = 0

    def add(self, block: np.ndarray) -> Iterator[Recording]:
        """Take the next samples, a (channel, sample) array; yield the pieces they complete."""
        if block.shape[1] == 0:
            return
        self.pending.append(block)
        self.n_pending += block.shape[1]
        while self.n_pending >= self.max_samples + 2:
            yield self._cut(self.max_samples)

    def close(self) -> Iterator[Recording]:
        """The last piece (or two) after the last block."""
        if self.n_pending > self.max_samples:
            yield self._cut(self.n_pending - 2)
        if self.n_pending:
            yield self._cut(self.n_pending)

    def _cut(self, n: int) -> Recording:
        parts = []
        need = n
        while need:
            head = self.pending[0]
            take = min(need, head.shape[1])
            parts.append(head[:, :take])
            if take == head.shape[1]:
                self.pending.pop(0)
            else:
                self.pending[0] = head[:, take:]
            need -= take
        channels = np.concatenate(parts, axis=1)  # always a new array
        piece = self.make(channels, self.first)
        self.first += n
        self.n_pending -= n
        return piece
