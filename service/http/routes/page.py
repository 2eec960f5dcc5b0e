"""``GET /``: the page a person uses (``service/http/static/index.html``, when present).

The page itself (HTML, CSS, a small script; no build step) is written separately; until it
exists ``GET /`` says where the API and its documentation are. The formats the page names and
its file inputs accept are filled in from the one table of formats
(:mod:`diagnostics.recordings.formats`): ``{{format_titles}}`` and ``{{accept}}`` in the HTML.
"""

from __future__ import annotations

import functools
import html
from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse, HTMLResponse, Response

router = APIRouter(tags=["page"])

STATIC_DIR = Path(__file__).resolve().parents[1] / "static"
INDEX = STATIC_DIR / "index.html"
EXAMPLE_NAME = "planet1-runout.mcap"

_PLACEHOLDER = """<!doctype html><html lang="en"><meta charset="utf-8"><title>sidebands</title>
<h1>sidebands</h1><p>The diagnosis service is running. The API is described at
<a href="/docs">/docs</a> (<a href="/openapi.json">OpenAPI</a>); try
<code>curl -F file=@examples/recordings/planet1-runout.mcap http://HOST/v1/diagnoses</code>.</p>
</html>"""


@router.get("/", include_in_schema=True, summary="The web page", response_class=HTMLResponse,
            responses={200: {"content": {"text/html": {}},
                             "description": "The page to upload a recording and look at its "
                                            "annotated order spectrum."}})
async def page() -> Response:
    """The page for a person: drop a recording, see its order spectrum and attribution."""
    if INDEX.is_file():
        return HTMLResponse(page_html())
    return HTMLResponse(_PLACEHOLDER)


@functools.cache
def page_html() -> str:
    """``index.html`` with the formats read filled in (HTML-escaped)."""
    from diagnostics.recordings.formats import accept_list, format_titles

    text = INDEX.read_text(encoding="utf-8")
    for key, value in (("format_titles", format_titles()), ("accept", accept_list())):
        text = text.replace("{{" + key + "}}", html.escape(value))
    return text


@router.get(f"/examples/{EXAMPLE_NAME}", summary="The bundled example recording",
            response_class=FileResponse,
            responses={200: {"content": {"application/vnd.mcap": {
                "schema": {"type": "string", "format": "binary"}}},
                "description": "A 10 s, 20 kHz MCAP record of a planet-1 run-out (its scenario "
                               "in the metadata), to try the service with."},
                404: {"description": "Not bundled with this installation."}})
async def example_recording() -> Response:
    """The example the page offers and ``make run`` prints a ``curl`` line for."""
    from service.http.jobs import EXAMPLE_RECORDING

    if not EXAMPLE_RECORDING.is_file():
        return Response(status_code=404)
    return FileResponse(EXAMPLE_RECORDING, media_type="application/vnd.mcap",
                        filename=EXAMPLE_NAME)
