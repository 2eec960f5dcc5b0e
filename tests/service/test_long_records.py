"""A 10-minute record at 51.2 kHz (30.7 M samples), in MCAP and in CSV, diagnosed within 2 GB.

Issue 10's acceptance case: ``sidebands diagnose`` reads and diagnoses the record in segments
(``DiagnosisSettings.max_segment_samples``), so its peak memory is that of a segment, not of the
record. The record is the kinematic window model of ``bench/long_records.py`` (the paper's
80/30/140 set, planet-1 run-out, noise, tachometer), written with ``write_recording``; it is
diagnosed by the command line in a child process whose peak resident set (``VmHWM``: Linux
keeps ``ru_maxrss`` across ``fork`` + ``exec``, so the child's own high-water mark is read from
``/proc``) must stay under 2 GB, with planet 1 attributed. About 30 s of CPU per format.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bench.long_records import FAULT, gear_tables, synthesise
from diagnostics.recordings import Recording, read_recording, write_recording
from diagnostics.settings import DEFAULT_SETTINGS

from .conftest import ENV

SAMPLE_RATE_HZ = 51_200.0
TEN_MINUTES = int(600 * SAMPLE_RATE_HZ)
LIMIT_MB = 2048.0

#: Run in the child: the command line's diagnosis, then the child's own peak resident set.
CHILD = """
import contextlib, io, json, sys
from service.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = main(["diagnose", sys.argv[1], "--json"])
with open("/proc/self/status") as fh:
    hwm = next(float(l.split()[1]) / 1024 for l in fh if l.startswith("VmHWM:"))
print(json.dumps({"code": code, "peak_mb": hwm, "report": json.loads(out.getvalue())}))
"""


@pytest.fixture(scope="module")
def ten_minutes() -> Recording:
    accel, tacho = synthesise(TEN_MINUTES)
    accel.flags.writeable = False
    tacho.flags.writeable = False
    return Recording(SAMPLE_RATE_HZ, 0.0, accel, tacho, {}, gear_tables(),
                     {"faults": [{"member": FAULT.member, "planet": FAULT.planet}]})


@pytest.mark.parametrize("extension", [".mcap", ".csv"])
def test_a_ten_minute_record_is_diagnosed_within_2_gb(ten_minutes: Recording, extension: str,
                                                      tmp_path: Path) -> None:
    """30.7 M samples are 4 segments of 2**23: the child holds about two segments and one
    segment's analysis (about 1 GB), where reading and diagnosing the whole record took 2.4 GB
    for the read alone; the planet-1 family shows in every segment."""
    path = tmp_path / f"ten-minutes{extension}"
    write_recording(ten_minutes, path)
    done = subprocess.run([sys.executable, "-c", CHILD, str(path)], env=ENV, check=True,
                          capture_output=True, text=True, timeout=600)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    report = result["report"]
    assert result["code"] == 0
    assert result["peak_mb"] < LIMIT_MB
    assert [(a["source"], a["planet"]) for a in report["attributions"]] == [("planet", 1)]
    assert report["record"]["duration_s"] == pytest.approx(600.0)
    assert report["warnings"][0].startswith("diagnosed in 4 segments")
    assert any("planet 1 run-out found in 4 of 4 segments" in w for w in report["warnings"])


def test_a_record_of_one_segment_gives_the_report_of_a_whole_read(tmp_path: Path) -> None:
    """Up to max_segment_samples nothing changes: the JSON report through the segmented reader
    is byte for byte that of read_recording + diagnose (today's path)."""
    from diagnostics.diagnosis import diagnose, gear_context
    from service.usecases import diagnose_source

    n = int(20 * SAMPLE_RATE_HZ)
    assert n <= DEFAULT_SETTINGS.max_segment_samples
    accel, tacho = synthesise(n)
    record = Recording(SAMPLE_RATE_HZ, 0.0, accel, tacho, {}, gear_tables())
    for extension in (".mcap", ".csv"):
        path = tmp_path / f"short{extension}"
        write_recording(record, path)
        whole = read_recording(path)
        expected = diagnose(whole, gear_context(whole)).report.model_dump_json(indent=2)
        assert diagnose_source(path).report.model_dump_json(indent=2) == expected


def test_the_segment_setting_reaches_the_reader_and_is_raised_to_the_resolution(
        tmp_path: Path) -> None:
    """20 s at 2.857 rev/s with max_segment_samples = 2**16 (1.3 s, 3.7 revolutions): the
    80/30/140 families need 24 revolutions plus two, 8.4 s, so the segments are raised to that
    length: two of them, the 3.6 s left over joined to the second."""
    from diagnostics.settings import DiagnosisSettings
    from service.usecases import diagnose_source

    accel, tacho = synthesise(int(20 * SAMPLE_RATE_HZ))
    path = tmp_path / "twenty-seconds.csv"
    write_recording(Recording(SAMPLE_RATE_HZ, 0.0, accel, tacho, {}, gear_tables()), path)
    report = diagnose_source(path, settings=DiagnosisSettings(max_segment_samples=2**16)).report
    assert report.warnings[0].startswith("diagnosed in 2 segments of about 9.1 s")
    assert "joined to the last segment" in report.warnings[0]
    assert report.record.duration_s == pytest.approx(20.0)
