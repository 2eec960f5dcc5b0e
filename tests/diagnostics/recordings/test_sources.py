"""Sources and targets: what readers take, what messages call them, and format sniffing."""

from __future__ import annotations

import io

import pytest

from diagnostics.errors import RecordingError
from diagnostics.recordings.sources import MCAP_MAGIC, buffer_of, describe, sniff_format


@pytest.mark.parametrize("head", [
    MCAP_MAGIC,
    MCAP_MAGIC + b"\x01\x00\x00",
])
def test_mcap_is_told_by_its_magic(head: bytes) -> None:
    """Every MCAP file starts with the 8 magic bytes \\x89MCAP0\\r\\n (MCAP specification)."""
    assert sniff_format(head) == "mcap"


@pytest.mark.parametrize("head", [
    b"time_s,acceleration_m_s2\n0,1\n",
    b"time_s,acceleration_m_s2\r\n",
    b"time_s,acceleration_m_s2\r0,1\r",  # classic Mac OS line ends
    b"\xef\xbb\xbftime_s,acceleration_m_s2\n",  # a spreadsheet's byte-order mark
    b" time_s ,acceleration_m_s2\n",
    b"time_s\n",
    b"time_s",  # the whole file: its end ends the cell
])
def test_csv_is_told_by_its_first_header_cell(head: bytes) -> None:
    """The contract's CSV header always begins with time_s, whatever the other columns are."""
    assert sniff_format(head) == "csv"


@pytest.mark.parametrize("head", [
    b"",
    b"\x89MCAP",  # too short to hold the magic
    b"timestamp,acceleration\n",
    b"time_sec,acceleration_m_s2\n",
    b"acceleration_m_s2,time_s\n",
    b'"time_s",acceleration_m_s2\n',  # quoted cells are not the contract's header
    b"{\"samples\": [1, 2]}",
])
def test_anything_else_is_not_told(head: bytes) -> None:
    """Neither magic nor header: no guess, the caller names the format."""
    assert sniff_format(head) is None


def test_where_names_the_source(tmp_path) -> None:
    """Messages start with the given name (a spooled upload is named as its user knows it, not
    by its temporary path), else the path, a file object's own name, or a placeholder that
    says what kind of source it was."""
    assert describe(tmp_path / "a.csv") == str(tmp_path / "a.csv")
    assert describe(tmp_path / "a.csv", "file 'a.csv'") == "file 'a.csv'"
    assert describe(b"time_s") == "<bytes>"
    assert describe(b"time_s", "upload.csv") == "upload.csv"
    assert describe(io.BytesIO()) == "<file object>"
    with open(tmp_path / "b.mcap", "wb") as fh:
        assert describe(fh) == str(tmp_path / "b.mcap")


def test_source_of_another_type_is_a_programming_error() -> None:
    """An int or a list is not a recording in any form: TypeError, not bad input."""
    with pytest.raises(TypeError, match="path, bytes or a binary file object, not int"):
        describe(3)


def test_text_file_object_is_a_programming_error(tmp_path) -> None:
    """A file opened in text mode would decode the bytes: say how to open it."""
    with pytest.raises(TypeError, match=r"open it in binary mode \('rb'\)"):
        buffer_of(io.StringIO("time_s"), "<file object>")


def test_unreadable_file_object_is_a_recording_error() -> None:
    """An I/O error while reading an upload is bad input naming the source, as for paths."""
    class Broken(io.RawIOBase):
        def readable(self) -> bool:
            return True

        def readinto(self, b) -> int:
            raise OSError(5, "Input/output error")

    with pytest.raises(RecordingError, match="^upload: cannot read the file: Input/output error"):
        buffer_of(Broken(), "upload")
