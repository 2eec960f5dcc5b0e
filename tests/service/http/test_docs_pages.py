"""``/docs`` (Swagger UI) and ``/redoc`` (ReDoc) come from the installation: no URL of another host.

Without internet FastAPI's own pages are blank (they load from a CDN). Here every script, style
and icon the pages name is of the service and answers 200; the browser test (test_page.py) shows
Swagger UI drawn in a Chromium that has no other host to reach.
"""

from __future__ import annotations

from html.parser import HTMLParser
from urllib.parse import urljoin, urlsplit

import httpx
import pytest

from service.http.docs_pages import CONTENT_SECURITY_POLICY
from tests.service.http.conftest import Server


class _Urls(HTMLParser):
    """Every ``src`` and ``href`` of a page, and the spec URL Swagger UI or ReDoc is given."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.urls += [value for name, value in attrs
                      if name in ("src", "href", "spec-url") and value is not None]


def urls_of(html: str) -> list[str]:
    parser = _Urls()
    parser.feed(html)
    return parser.urls


@pytest.mark.parametrize("path", ["/docs", "/redoc"])
def test_documentation_pages_load_only_from_the_service(server: Server, path: str) -> None:
    """Each URL the page names is relative or of the service itself, and answers 200."""
    page = httpx.get(f"{server.url}{path}", timeout=30)
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert page.headers["content-security-policy"] == CONTENT_SECURITY_POLICY
    html = page.text
    urls = urls_of(html)
    assert len(urls) >= 2  # the script and the icon at least
    assert "http://" not in html.replace(server.url, "") and "https://" not in html
    own = urlsplit(server.url).netloc
    for url in urls:
        absolute = urljoin(f"{server.url}{path}", url)
        assert urlsplit(absolute).netloc == own, url
        r = httpx.get(absolute, timeout=30)
        assert r.status_code == 200 and r.content, (url, r.status_code)


def test_swagger_ui_is_given_the_services_openapi_document(server: Server) -> None:
    """The page's script is Swagger UI's bundle, and the document it loads is /openapi.json."""
    html = httpx.get(f"{server.url}/docs", timeout=30).text
    assert "SwaggerUIBundle(" in html and "url: '/openapi.json'" in html
    bundle = httpx.get(urljoin(f"{server.url}/docs", next(u for u in urls_of(html)
                                                         if u.endswith(".js"))), timeout=30)
    assert "SwaggerUIBundle" in bundle.text
    assert httpx.get(f"{server.url}/openapi.json", timeout=30).json()["info"]["title"] == "sidebands"
