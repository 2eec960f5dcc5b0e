"""Fixed-sensor recordings: the :class:`Recording` type and the contract's CSV and MCAP files.

Read and write either format from a path, ``bytes`` or a binary file object::

    from diagnostics.recordings import read_recording, recording_to_bytes, write_recording

    record = read_recording("run.mcap")                  # format from the extension
    record = read_recording(upload_bytes, name="up.csv")  # format sniffed from the content
    data = recording_to_bytes(record, "mcap")
    write_recording(record, "copy.csv")                  # atomic; also writes copy.json

A record of any length is read piece by piece, in memory bounded by the piece::

    for piece in read_segments("long.csv", max_samples=1 << 20):
        ...                                              # consecutive Recordings

The formats, their precision and their error messages are described in docs/recordings.md.
The format-specific functions (:func:`read_csv`, :func:`write_csv`, :func:`side_file_path`,
:func:`read_mcap`, :func:`write_mcap`) are loaded on first use: their modules load numba and
the MCAP libraries, which importing :class:`Recording` alone should not wait for.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from diagnostics.lazy_exports import lazy_exports
from diagnostics.recordings.atomic import atomic_files
from diagnostics.recordings.sources import Source, Target, sniff_format

if TYPE_CHECKING:
    from diagnostics.recordings.csv_format import read_csv, side_file_path, write_csv
    from diagnostics.recordings.file_io import read_recording, recording_to_bytes, write_recording
    from diagnostics.recordings.mcap_format import read_mcap, write_mcap
    from diagnostics.recordings.recording import Recording
    from diagnostics.recordings.segments import RecordLength, read_segments, recording_length

#: The format-specific functions, imported when first asked for (PEP 562); the record type and
#: the readers too (they load numpy), so that the table of formats
#: (:mod:`diagnostics.recordings.formats`) is read without them.
_LAZY = {
    "Recording": "diagnostics.recordings.recording",
    "read_recording": "diagnostics.recordings.file_io",
    "recording_to_bytes": "diagnostics.recordings.file_io",
    "write_recording": "diagnostics.recordings.file_io",
    "read_csv": "diagnostics.recordings.csv_format",
    "write_csv": "diagnostics.recordings.csv_format",
    "side_file_path": "diagnostics.recordings.csv_format",
    "read_mcap": "diagnostics.recordings.mcap_format",
    "write_mcap": "diagnostics.recordings.mcap_format",
    "read_segments": "diagnostics.recordings.segments",
    "recording_length": "diagnostics.recordings.segments",
    "RecordLength": "diagnostics.recordings.segments",
}

__all__ = [
    "RecordLength",
    "Recording",
    "Source",
    "Target",
    "atomic_files",
    "read_csv",
    "read_mcap",
    "read_recording",
    "read_segments",
    "recording_length",
    "recording_to_bytes",
    "side_file_path",
    "sniff_format",
    "write_csv",
    "write_mcap",
    "write_recording",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
