"""The recording formats read, in one table: every list of them (messages, help, the service's
415, its OpenAPI document and its page) is made from :data:`READ_FORMAT_TABLE`.

Importing this module loads nothing but the standard library (the command line builds its help
from it before any heavy import). How each format is read is in docs/recordings.md.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ReadFormat:
    """One format the readers take.

    Attributes
    ----------
    name : str
        The format's name as ``read_recording(format=...)`` takes it.
    title : str
        How a person names it in a message.
    extensions : tuple of str
        The file name endings read as this format (lower case; any case is accepted).
    told_by : str
        What in its first bytes tells the format when the name does not.
    media_types : tuple of str
        Media types a browser may give such a file (for a file input's ``accept``).
    """

    name: str
    title: str
    extensions: tuple[str, ...]
    told_by: str
    media_types: tuple[str, ...] = ()


#: Every format read: the contract's two (CSV, MCAP) and the acquisition formats. A ``.csv``
#: whose header is not the contract's is read as delimited text.
READ_FORMAT_TABLE: tuple[ReadFormat, ...] = (
    ReadFormat("csv", "CSV", (".csv",), "a header row whose first cell is time_s", ("text/csv",)),
    ReadFormat("mcap", "MCAP", (".mcap",), "the MCAP magic bytes"),
    ReadFormat("mat", "MATLAB .mat (v5, v7.3)", (".mat",), "a MAT-file or HDF5 header"),
    ReadFormat("tdms", "TDMS", (".tdms",), "the TDMS lead-in TDSm"),
    ReadFormat("wav", "WAV", (".wav",), "a RIFF/WAVE header", ("audio/wav",)),
    ReadFormat("text", "delimited text", (".txt", ".tsv", ".dat", ".asc"),
               "first lines holding a row of delimited numbers", ("text/plain",)),
)


def format_titles(conjunction: str = "or") -> str:
    """The formats' titles in words: ``"CSV, MCAP, ..., WAV or delimited text"``."""
    titles = [f.title for f in READ_FORMAT_TABLE]
    return f"{', '.join(titles[:-1])} {conjunction} {titles[-1]}"


def format_extensions(separator: str = "|") -> str:
    """Every extension read, e.g. ``".csv|.mcap|.mat|..."`` (for usage lines and help)."""
    return separator.join(e for f in READ_FORMAT_TABLE for e in f.extensions)


def accept_list() -> str:
    """A file input's ``accept`` attribute: every extension and media type."""
    return ",".join([*(e for f in READ_FORMAT_TABLE for e in f.extensions),
                     *(m for f in READ_FORMAT_TABLE for m in f.media_types)])


def format_signatures() -> str:
    """Each format with what tells it: ``"CSV: a header row ...; MCAP: the MCAP magic bytes;
    ..."`` (for the messages about a file in none of them)."""
    return "; ".join(f"{f.title}: {f.told_by}" for f in READ_FORMAT_TABLE)
