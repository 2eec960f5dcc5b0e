"""Every list of the formats read is made from one table (diagnostics.recordings.formats): the
415 answer and the OpenAPI document, the page, the command line's help and docs/service.md each
name every format of it."""

from __future__ import annotations

import html
import re

import httpx

from diagnostics.recordings.formats import READ_FORMAT_TABLE
from diagnostics.recordings.sources import READ_EXTENSIONS, READ_FORMATS
from service.cli import build_parser
from tests.service.http.conftest import API_KEYS, REPO, Server

EXTENSIONS = [e for f in READ_FORMAT_TABLE for e in f.extensions]


def test_readers_take_the_tables_formats() -> None:
    """The readers' own lists are the table's: a format added there is read and named."""
    assert READ_FORMATS == tuple(f.name for f in READ_FORMAT_TABLE)
    assert list(READ_EXTENSIONS) == EXTENSIONS
    assert len(READ_FORMATS) == 6


def test_415_names_every_format_and_what_tells_it(server: Server) -> None:
    r = httpx.post(f"{server.url}/v1/diagnoses", headers={"X-API-Key": API_KEYS[0]}, timeout=60,
                   files={"file": ("notes.bin", b"\x00\x01 not a recording", "text/csv")})
    assert r.status_code == 415
    detail = r.json()["detail"]
    assert all(f"{f.title}: {f.told_by}" in detail for f in READ_FORMAT_TABLE), detail


def test_openapi_file_field_and_415_name_every_format(server: Server) -> None:
    doc = httpx.get(f"{server.url}/openapi.json", timeout=30).json()
    post = doc["paths"]["/v1/diagnoses"]["post"]
    field = post["requestBody"]["content"]["multipart/form-data"]["schema"]["properties"]["file"]
    refused = post["responses"]["415"]["description"]
    for f in READ_FORMAT_TABLE:
        assert f.title in field["description"], field["description"]
        assert f.title in refused, refused


def test_page_accepts_and_names_every_format(server: Server) -> None:
    """Both file inputs accept every extension; the page's words (and its script's, through
    ``data-formats``) name every format; no placeholder is left."""
    page = httpx.get(f"{server.url}/", timeout=30).text
    assert "{{" not in page
    accepts = re.findall(r'<input type="file"[^>]*?accept="([^"]*)"', page, flags=re.S)
    assert len(accepts) == 2
    for accept in accepts:
        assert set(EXTENSIONS) <= set(html.unescape(accept).split(","))
    formats = html.unescape(re.search(r'<body data-formats="([^"]*)"', page).group(1))
    assert all(f.title in formats for f in READ_FORMAT_TABLE), formats


def test_cli_help_names_every_format() -> None:
    sub = next(a for a in build_parser()._actions if hasattr(a, "choices") and a.choices
               and "diagnose" in a.choices).choices["diagnose"]
    text = " ".join(sub.format_help().split())
    assert all(f.title in text for f in READ_FORMAT_TABLE), text
    assert all(e in text for e in EXTENSIONS), text


def test_service_docs_name_every_format() -> None:
    """docs/service.md's `file` field and 415 rows (written by hand) name every format."""
    doc = (REPO / "docs" / "service.md").read_text()
    rows = [line for line in doc.splitlines() if line.startswith(("| `file`", "| 415"))]
    assert len(rows) == 2
    for line in rows:
        assert all(f.title in line for f in READ_FORMAT_TABLE), line
