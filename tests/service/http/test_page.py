"""The page ``GET /`` in a real headless Chromium against a real uvicorn process.

Debian's ``chromium`` (``apt-get install -y chromium``), driven by Playwright's Python API with
that executable (Playwright's own browser download is never used), a fresh profile per module.
The service is the session's (:func:`tests.service.http.conftest.server`: API keys on, so the
page's key field is exercised too).

Screenshots: every run saves ``page.png`` under the test's ``tmp_path``; with
``SIDEBANDS_PAGE_SCREENSHOT=docs/images/page.png`` the same picture is also written there (how the
README's image is made)::

    SIDEBANDS_PAGE_SCREENSHOT=docs/images/page.png PYTHONPATH=$PWD \\
        python -m pytest -q -p no:cacheprovider tests/service/http/test_page.py -k screenshot
"""

from __future__ import annotations

import json
import os
import re
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pytest
from scipy.io import savemat

from diagnostics.recordings.file_io import read_recording
from diagnostics.recordings.formats import READ_FORMAT_TABLE
from tests.service.http.conftest import API_KEYS, REPO, SAMPLE_RATE_HZ, Recorded, Server

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
EXAMPLE = REPO / "examples" / "recordings" / "planet1-runout.mcap"
#: A diagnosis of the example takes a second or two on a warm worker; generous for a busy CI.
DIAGNOSIS_TIMEOUT_MS = 120_000

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="the browser tests need Debian's chromium at /usr/bin/chromium "
           "(apt-get install -y chromium); it is not installed here")


@dataclass
class Browser:
    """A Chromium profile and what its pages did that a test may object to."""

    context: object
    requests: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    def open(self, server: Server) -> Tab:
        page = self.context.new_page()
        tab = Tab(page)
        page.on("request", lambda r: self.requests.append(r.url))
        page.on("pageerror", lambda e: self.errors.append(str(e)))
        # Listening from the start turns Playwright's file-chooser interception on before any
        # key is pressed (enabled by a first expect_file_chooser, it races the key press).
        page.on("filechooser", tab.choosers.append)
        page.goto(f"{server.url}/")
        return tab


@dataclass
class Tab:
    """A page, and the file choosers it opened (intercepted: no native dialog)."""

    page: object
    choosers: list = field(default_factory=list)

    def choose_with_key(self, key: str, path: Path) -> None:
        """Press ``key`` on the focused element; a file chooser must open, and gets ``path``."""
        opened = len(self.choosers)
        self.page.keyboard.press(key)
        for _ in range(50):
            if len(self.choosers) > opened:
                self.choosers[-1].set_files(str(path))
                return
            self.page.wait_for_timeout(100)
        raise AssertionError(f"pressing {key!r} opened no file chooser")


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Browser]:
    """Headless Debian Chromium with a fresh user-data directory, 1280 x 900 CSS pixels."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=str(CHROMIUM),
            headless=True, args=CHROMIUM_ARGS, viewport={"width": 1280, "height": 900},
            accept_downloads=True)
        try:
            yield Browser(context)
        finally:
            context.close()


@pytest.fixture
def tab(browser: Browser, server: Server) -> Iterator[Tab]:
    """A fresh tab on the page; no script error may happen in it."""
    errors_before = len(browser.errors)
    opened = browser.open(server)
    yield opened
    opened.page.close()
    assert browser.errors[errors_before:] == []


@pytest.fixture
def page(tab: Tab) -> object:
    """The fresh tab's page."""
    return tab.page


@pytest.fixture(scope="module")
def diagnosed(browser: Browser, server: Server) -> Iterator[object]:
    """The page after uploading the bundled example from disk (with the API key) and pressing
    Diagnose, once for the tests that only read what it shows."""
    page = browser.open(server).page
    page.set_input_files("#file", str(EXAMPLE))
    page.fill("#api-key", API_KEYS[0])
    page.click("#submit")
    wait_for_report(page)
    yield page
    page.close()


def api_answer(server: Server, path: Path | None, *, key: str | None = API_KEYS[0],
               content: bytes | None = None, name: str | None = None) -> httpx.Response:
    """``POST /v1/diagnoses`` of a file as a machine client sends it (no spectrum)."""
    body = content if content is not None else path.read_bytes()
    headers = {"X-API-Key": key} if key else {}
    return httpx.post(f"{server.url}/v1/diagnoses", headers=headers, timeout=120.0,
                      files={"file": (name or path.name, body, "application/octet-stream")})


def wait_for_report(page) -> None:
    """Wait until the spectrum is drawn; an error shown instead fails at once, with its words."""
    page.wait_for_selector('#spectrum[data-drawn="true"], #error:not([hidden])',
                           timeout=DIAGNOSIS_TIMEOUT_MS)
    if page.is_visible("#error"):
        raise AssertionError(f"the page shows an error: {page.inner_text('#error')}")


def tab_to(page, element_id: str, max_presses: int = 20) -> None:
    """Press Tab until the element has the focus (fails if it is not in the tab order)."""
    for _ in range(max_presses):
        if page.evaluate("document.activeElement && document.activeElement.id") == element_id:
            return
        page.keyboard.press("Tab")
    raise AssertionError(f"#{element_id} not reached with {max_presses} presses of Tab")


# -- the bundled example ----------------------------------------------------------------------

def test_uploaded_example_shows_planet_one_in_the_table(diagnosed) -> None:
    """The example is a 20 um run-out of planet 1 (AM): its sideband family H_m +/- H_p/c + k
    stands ~45 dB over the floor and the planet-pass windows (Eq. 16) name planet 1."""
    rows = diagnosed.locator("#attribution-table tr.attribution")
    assert rows.count() == 1
    assert rows.first.get_attribute("data-source") == "planet"
    assert rows.first.get_attribute("data-planet") == "1"
    # The confidence is calibrated (a probability, never a bare 100 %): a clear fault reads 90 % up.
    shown = re.findall(r"\t(\d+(?:\.\d+)?) %\t", rows.first.inner_text())
    assert shown and float(shown[0]) >= 90.0
    assert "planet 1" in diagnosed.inner_text("#verdict")
    assert "planet 1" in diagnosed.inner_text("#status")  # announced (aria-live)


def test_spectrum_is_drawn_with_every_family_marked(diagnosed) -> None:
    """Every member's family is drawn: the planet family's lines (detected) and the sun's as
    ticks, and the held ring's row says it has no line off the healthy grid (H_r/c = 1)."""
    svg = diagnosed.locator("#spectrum")
    assert svg.get_attribute("data-members").split() == ["sun", "ring", "planet"]
    planet = diagnosed.locator('#spectrum g.family[data-member="planet"]')
    assert planet.get_attribute("data-detected") == "true"
    assert int(planet.get_attribute("data-lines")) > 20
    assert planet.locator("line").count() == int(planet.get_attribute("data-lines"))
    assert diagnosed.locator('#spectrum g.family[data-member="sun"] line').count() > 20
    assert "no ring line" in diagnosed.locator('#spectrum g.family[data-member="ring"]').text_content()
    trace = diagnosed.locator("#spectrum path.trace").get_attribute("d")
    assert trace.count("L") > 1000  # every bin of the band, not a thumbnail
    legend = diagnosed.inner_text("#legend")
    assert all(f"{m} family" in legend for m in ("sun", "ring", "planet"))
    # Without a baseline the held ring is unjudged, in the legend as in the report's notes.
    status = {m: diagnosed.get_attribute(f'#legend li[data-member="{m}"]', "data-status")
              for m in ("sun", "ring", "planet")}
    assert status == {"sun": "healthy", "ring": "unjudged", "planet": "faulty"}
    assert "not judgeable" in diagnosed.inner_text('#legend li[data-member="ring"]')
    assert "Cannot be judged: ring" in diagnosed.inner_text("#notes")


def test_every_attributed_line_is_labelled_with_order_and_family(diagnosed) -> None:
    """Each evidence line of the table (all within 25 orders of H_m = 140 here) has a label on
    the spectrum carrying its order and family, in the planet's colour."""
    evidence = diagnosed.eval_on_selector_all(
        "#attribution-table table.evidence tbody tr",
        "rows => rows.map(r => [r.cells[0].textContent, r.cells[1].textContent])")
    evidence = [tuple(line) for line in evidence]
    assert len(evidence) >= 4
    labels = diagnosed.eval_on_selector_all(
        "#spectrum g.callout",
        "gs => gs.map(g => [g.dataset.order, g.dataset.family, g.dataset.member, g.textContent])")
    assert sorted((order, family) for order, family, _, _ in labels) == sorted(evidence)
    for order, family, member, text in labels:
        assert member == "planet" and order in text and family in text


def test_labels_do_not_overlap(diagnosed) -> None:
    """No two line labels share a pixel, and every label lies inside the drawing."""
    boxes = diagnosed.eval_on_selector_all(
        "#spectrum g.callout rect.label-box",
        "rs => rs.map(r => { const b = r.getBoundingClientRect(); "
        "return [b.left, b.top, b.right, b.bottom]; })")
    frame = diagnosed.eval_on_selector(
        "#spectrum", "s => { const b = s.getBoundingClientRect(); "
                     "return [b.left, b.top, b.right, b.bottom]; }")
    assert len(boxes) >= 4
    for i, a in enumerate(boxes):
        assert frame[0] <= a[0] and a[2] <= frame[2] and frame[1] <= a[1] and a[3] <= frame[3]
        for b in boxes[i + 1:]:
            apart = a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1]
            assert apart, (a, b)


def test_download_is_the_reports_json_without_the_spectrum(diagnosed, server: Server) -> None:
    """The download link gives the report a machine client gets for the same upload (no
    spectrum): the page shows the service's answer, it computes nothing of its own."""
    with diagnosed.expect_download() as info:
        diagnosed.click("#download-report")
    download = info.value
    assert download.suggested_filename == "planet1-runout-diagnosis.json"
    downloaded = json.loads(Path(download.path()).read_text())
    assert "spectrum" not in downloaded
    assert downloaded == api_answer(server, EXAMPLE).json()


def test_page_loads_nothing_from_another_host(diagnosed, browser: Browser, server: Server) -> None:
    """Styles, script and data all come from the service (no CDN): the page works offline."""
    hosts = {urlsplit(url).netloc for url in browser.requests if url.startswith("http")}
    assert hosts == {urlsplit(server.url).netloc}
    assert {"/static/page.css", "/static/page.js"} <= {urlsplit(u).path for u in browser.requests}
    assert browser.errors == []


def test_screenshot(diagnosed, tmp_path: Path) -> None:
    """The whole page after the diagnosis, saved for a person to look at (and for the README
    when SIDEBANDS_PAGE_SCREENSHOT names where)."""
    shot = tmp_path / "page.png"
    diagnosed.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 50_000
    target = os.environ.get("SIDEBANDS_PAGE_SCREENSHOT")
    if target:
        Path(target).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(shot, target)


def test_example_button_diagnoses_the_bundled_example(page) -> None:
    """'Diagnose the bundled example' fetches it from the service and sends it: planet 1."""
    page.fill("#api-key", API_KEYS[1])
    page.click("#use-example")
    wait_for_report(page)
    assert page.locator("#attribution-table tr.attribution").first.get_attribute("data-planet") == "1"
    assert "planet1-runout.mcap" in page.inner_text("#results-title")


def test_csv_with_the_gear_set_typed_in_is_diagnosed(page, recordings: dict[str, Recorded]) -> None:
    """A CSV carries no gear set: the page picks 'from the text', the JSON typed in is sent as
    the form field, and the sun run-out simulated (H_m +/- H_s/c + k) is found."""
    record = recordings["sun"]
    page.set_input_files("#file", str(record.csv))
    assert page.is_checked("#gearset-from-text")
    assert page.is_visible("#gearset-example-note")  # the prefilled gear set is the example's
    page.fill("#gearset", json.dumps(record.gearset, indent=2))
    assert page.is_hidden("#gearset-example-note")  # edited: nothing to confirm
    page.fill("#api-key", API_KEYS[0])
    page.click("#submit")
    wait_for_report(page)
    row = page.locator("#attribution-table tr.attribution").first
    assert row.get_attribute("data-source") == "sun"
    assert page.locator('#spectrum g.callout[data-member="sun"]').count() >= 4


def test_csv_with_the_untouched_example_gear_set_is_not_sent_until_confirmed(
        page, browser: Browser, recordings: dict[str, Recorded]) -> None:
    """A CSV carries no gear set and the form's is the bundled example's: the page says it is
    only an example, and sends nothing until the person confirms it (or edits it)."""
    page.set_input_files("#file", str(recordings["sun"].csv))
    note = page.locator("#gearset-example-note")
    assert note.is_visible() and "only an example" in note.inner_text()
    page.fill("#api-key", API_KEYS[0])
    sent_before = sum("/v1/diagnoses" in url for url in browser.requests)
    page.click("#submit")
    error = page.locator("#error")
    error.wait_for(state="visible")
    assert "only the bundled example's" in error.inner_text() and "nothing was sent" in error.inner_text()
    assert page.evaluate("document.activeElement.id") == "gearset-confirm"
    page.wait_for_timeout(300)
    assert sum("/v1/diagnoses" in url for url in browser.requests) == sent_before
    # Restoring the example after a confirmation asks again; confirming sends it.
    page.check("#gearset-confirm")
    page.click("#reset-gearset")
    assert not page.is_checked("#gearset-confirm") and note.is_visible()
    page.check("#gearset-confirm")
    with page.expect_response(lambda r: "/v1/diagnoses" in r.url and r.request.method == "POST",
                              timeout=DIAGNOSIS_TIMEOUT_MS) as answered:
        page.click("#submit")
    assert answered.value.status in (200, 422)  # sent: the service judges the confirmed facts
    page.wait_for_selector('#spectrum[data-drawn="true"], #error:not([hidden])')
    assert "only the bundled example's" not in page.inner_text("#error")


def test_legend_agrees_with_the_verdict_with_a_baseline(page, server: Server,
                                                      recordings: dict[str, Recorded]) -> None:
    """The held ring judged against its baseline: the verdict says 'Faulty: ring', and the
    legend, the ring's row under the spectrum and the families table say the same member is
    faulty (its family moves no line off the grid, yet it is judged); every member's legend
    status is what the service's report says of it."""
    ring, healthy = recordings["ring"].mcap, recordings["healthy"].mcap
    page.set_input_files("#file", str(ring))
    page.set_input_files("#baseline", str(healthy))
    page.fill("#api-key", API_KEYS[0])
    page.click("#submit")
    wait_for_report(page)
    assert page.inner_text("#verdict").startswith("Faulty: ring")
    legend = page.locator('#legend li[data-member="ring"]')
    assert legend.get_attribute("data-status") == "faulty"
    assert "not judgeable" not in legend.inner_text() and "faulty" in legend.inner_text()
    row = page.locator('#spectrum g.family[data-member="ring"]')
    assert row.get_attribute("data-status") == "faulty"
    assert "not judgeable" not in row.text_content()
    judged = page.locator('#families tr[data-member="ring"] td').nth(2).inner_text()
    assert judged == "yes, against the baseline"
    report = httpx.post(f"{server.url}/v1/diagnoses", headers={"X-API-Key": API_KEYS[0]},
                        timeout=120.0, files={"file": (ring.name, ring.read_bytes()),
                                              "baseline": (healthy.name, healthy.read_bytes())}
                        ).json()
    attributed = {a["source"] for a in report["attributions"]}
    unjudged = {u["member"] for u in report["unjudged"]}
    for member in ("sun", "ring", "planet"):
        expected = ("faulty" if member in attributed else
                    "unjudged" if member in unjudged or member not in report["judged_members"]
                    else "healthy")
        status = page.get_attribute(f'#legend li[data-member="{member}"]', "data-status")
        assert status == expected, (member, report["unjudged"], report["judged_members"])


def test_baseline_file_judges_the_held_ring(page, recordings: dict[str, Recorded]) -> None:
    """The held ring's run-out moves no line (H_r/c = 1); with the healthy record as the
    baseline the page sends both and shows the ring found by the change of its grid lines."""
    page.set_input_files("#file", str(recordings["ring"].mcap))
    page.set_input_files("#baseline", str(recordings["healthy"].mcap))
    page.fill("#api-key", API_KEYS[0])
    page.click("#submit")
    wait_for_report(page)
    row = page.locator("#attribution-table tr.attribution").first
    assert row.get_attribute("data-source") == "ring"
    assert "baseline-change" in row.inner_text()


def test_a_declared_known_line_is_noted_as_no_evidence(page, server: Server,
                                                      recordings: dict[str, Recorded]) -> None:
    """A line the gear-set file declares as the machine's own (here a bearing order of the
    carrier shaft placed on the planet-2 family's strongest line) is taken out of the evidence:
    the page's notes name it, say it is not evidence and which candidate it explains."""
    record = recordings["planet2"]
    plain = api_answer(server, record.mcap).json()
    strongest = plain["attributions"][0]["evidence"][0]["order"]
    gearset = {**record.gearset, "known_lines": {"bearings": [
        {"name": "cage", "shaft": "carrier", "order": strongest, "harmonics": 1}]}}
    page.set_input_files("#file", str(record.csv))
    page.fill("#gearset", json.dumps(gearset, indent=2))
    page.fill("#api-key", API_KEYS[0])
    page.click("#submit")
    wait_for_report(page)
    note = page.locator("#notes li.known-line")
    assert note.count() == 1
    text = note.inner_text()
    assert "Known line: cage" in text and "not evidence" in text and "planet: H_m" in text


# -- errors in words --------------------------------------------------------------------------

def test_mat_file_with_its_channel_chosen_in_the_file_options(
        page, recordings: dict[str, Recorded], tmp_path: Path) -> None:
    """A MATLAB file of bare vectors lacks the rate and has two channels: the File options send
    them as the form fields, and the planet-2 run-out it holds is found."""
    record = read_recording(recordings["planet2"].mcap)
    path = tmp_path / "rig.mat"
    savemat(path, {"DE_accel": record.acceleration_m_s2, "tacho": record.tachometer_v})
    page.set_input_files("#file", str(path))
    assert page.is_checked("#gearset-from-text")
    page.fill("#gearset", json.dumps(recordings["planet2"].gearset, indent=2))
    page.click("#file-options summary")
    page.fill("#sample-rate", str(SAMPLE_RATE_HZ))
    page.fill("#channel", "DE_accel")
    page.fill("#tachometer-channel", "tacho")
    page.fill("#api-key", API_KEYS[0])
    page.click("#submit")
    wait_for_report(page)
    row = page.locator("#attribution-table tr.attribution").first
    assert (row.get_attribute("data-source"), row.get_attribute("data-planet")) == ("planet", "2")


def test_text_file_shows_the_servers_message(page, server: Server, tmp_path: Path) -> None:
    """A text file is in none of the formats read: the page shows the service's 415 and its detail,
    word for word, and no result."""
    notes = tmp_path / "notes.txt"
    notes.write_text("gearbox inspection notes\nplanet 2 looked fine\n")
    expected = api_answer(server, notes)
    assert expected.status_code == 415
    page.set_input_files("#file", str(notes))
    page.check("#gearset-confirm")  # a text file carries no gear set: the example's, confirmed
    page.fill("#api-key", API_KEYS[0])
    page.click("#submit")
    error = page.locator("#error")
    error.wait_for(state="visible", timeout=DIAGNOSIS_TIMEOUT_MS)
    assert error.get_attribute("role") == "alert"
    text = error.inner_text()
    assert "415" in text and expected.json()["detail"] in text
    heading = page.inner_text("#error .title")
    assert all(f.title in heading for f in READ_FORMAT_TABLE), heading
    assert page.locator("#results").is_hidden()


def test_missing_api_key_shows_the_servers_message(page, server: Server) -> None:
    """The service has keys set; without one the page shows the 401's detail (how to send a
    key) in the page."""
    expected = api_answer(server, EXAMPLE, key=None)
    assert expected.status_code == 401
    page.set_input_files("#file", str(EXAMPLE))
    page.click("#submit")
    error = page.locator("#error")
    error.wait_for(state="visible", timeout=DIAGNOSIS_TIMEOUT_MS)
    assert expected.json()["detail"] in error.inner_text()


@pytest.mark.parametrize("path, drawn, operation", [
    ("docs", ".swagger-ui .info .title", '.opblock-summary-path[data-path="/v1/diagnoses"]'),
    ("redoc", "h1", '[data-item-id*="diagnos"]')])
def test_api_documentation_is_drawn_offline(browser: Browser, server: Server, path: str,
                                            drawn: str, operation: str) -> None:
    """Swagger UI and ReDoc draw the service's API from the service's own files: this
    Chromium reaches no other host, and every request that leaves it is to the service."""
    page = browser.context.new_page()
    requests: list[str] = []
    errors: list[str] = []
    blocked: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    page.on("requestfailed", lambda r: blocked.append(r.url) if r.failure == "csp" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(f"{server.url}/{path}")
        page.wait_for_selector(drawn, timeout=60_000)
        assert "sidebands" in page.inner_text(drawn)
        page.wait_for_selector(operation, state="attached", timeout=60_000)
    finally:
        page.close()
    # ReDoc's bundle asks for its maker's logo from a CDN; the page's Content-Security-Policy
    # stops that in the browser (nothing leaves it), and the page draws without it.
    own = urlsplit(server.url).netloc
    elsewhere = [url for url in requests if url.startswith("http") and urlsplit(url).netloc != own]
    assert all(url in blocked for url in elsewhere), (elsewhere, blocked)
    assert own in {urlsplit(url).netloc for url in requests}
    assert errors == []


def test_submitting_without_a_recording_says_what_to_do(page) -> None:
    """Nothing chosen: no request, a message in the page, and the focus on the drop zone."""
    page.click("#submit")
    assert "No recording chosen" in page.inner_text("#error")
    assert page.evaluate("document.activeElement.id") == "drop-zone"


# -- the keyboard -----------------------------------------------------------------------------

@pytest.mark.parametrize("key", ["Enter", " "])
def test_drop_zone_opens_the_file_chooser_from_the_keyboard(tab: Tab, key: str) -> None:
    """The drop zone is in the tab order, shows its focus, and Enter or Space open the chooser."""
    page = tab.page
    tab_to(page, "drop-zone")
    outline = page.evaluate("(() => { const s = getComputedStyle(document.activeElement); "
                            "return [s.outlineStyle, s.outlineWidth]; })()")
    assert outline[0] != "none" and outline[1] != "0px"
    tab.choose_with_key(key, EXAMPLE)
    assert "planet1-runout.mcap" in page.inner_text("#drop-chosen")


def test_keyboard_only_diagnosis_with_the_typed_gear_set(tab: Tab) -> None:
    """Tab to the drop zone, choose the file, switch the gear set to the prefilled text with
    the arrow keys, type the key, press Enter: the prefilled gear set (the example's) is valid
    and gives planet 1, and the focus moves to the results."""
    page = tab.page
    tab_to(page, "drop-zone")
    tab.choose_with_key("Enter", EXAMPLE)
    tab_to(page, "gearset-from-recording")  # an MCAP picks "from the recording"
    page.keyboard.press("ArrowRight")
    assert page.is_checked("#gearset-from-text")
    tab_to(page, "api-key")
    page.keyboard.type(API_KEYS[1])
    page.keyboard.press("Enter")
    wait_for_report(page)
    assert page.evaluate("document.activeElement.id") == "results-title"
    assert page.locator("#attribution-table tr.attribution").first.get_attribute("data-planet") == "1"
