"""``POST /v1/diagnoses`` reads what acquisitions write (issue 10): MATLAB, WAV and delimited text,
with the facts such files lack given as form fields, as the CLI's flags give them.

The files are written here by the formats' own libraries (``scipy.io``) from a simulated planet
run-out, so the member to find is known; a file that needs a choice it was not given is refused
422 with the candidates and the form field that makes the choice.
"""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import numpy as np
import pytest
from scipy.io import savemat, wavfile

from diagnostics.recordings.file_io import read_recording
from tests.service.http.conftest import SAMPLE_RATE_HZ, Recorded


def planet2(recordings: dict[str, Recorded]) -> tuple[np.ndarray, np.ndarray, dict]:
    """The planet-2 run-out record's acceleration (m/s^2), tachometer (V) and gear set."""
    record = read_recording(recordings["planet2"].mcap)
    return record.acceleration_m_s2, record.tachometer_v, recordings["planet2"].gearset


def diagnose(client: httpx.Client, path: Path, gearset: dict, **fields: str) -> httpx.Response:
    return client.post("/v1/diagnoses", files={"file": (path.name, path.read_bytes())},
                       data={"gearset": json.dumps(gearset), **fields})


def test_mat_file_with_channel_and_sample_rate_fields_finds_the_planet(
        client: httpx.Client, recordings: dict[str, Recorded], tmp_path: Path) -> None:
    """A MATLAB file of bare vectors (no rate stored, two candidate channels) is read with the
    channel and rate given as form fields and diagnosed like its MCAP twin: planet 2."""
    accel, tacho, gearset = planet2(recordings)
    path = tmp_path / "rig.mat"
    savemat(path, {"DE_accel": accel, "tacho": tacho})
    r = diagnose(client, path, gearset, channel="DE_accel", tachometer_channel="tacho",
                 sample_rate_hz=str(SAMPLE_RATE_HZ))
    assert r.status_code == 200, r.text
    top = r.json()["attributions"][0]
    assert (top["source"], top["planet"]) == ("planet", 2)
    assert r.json()["record"]["sample_rate_hz"] == SAMPLE_RATE_HZ


def test_mat_file_without_a_channel_choice_lists_the_candidates(
        client: httpx.Client, recordings: dict[str, Recorded], tmp_path: Path) -> None:
    """Two vectors and no `channel`: which one is the accelerometer is not the service's guess
    to make; 422 names both and the form field that chooses."""
    accel, _, gearset = planet2(recordings)
    path = tmp_path / "two.mat"
    savemat(path, {"DE_accel": accel, "FE_accel": accel[::-1].copy()})
    r = diagnose(client, path, gearset, sample_rate_hz=str(SAMPLE_RATE_HZ))
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert "DE_accel" in detail and "FE_accel" in detail and "`channel`" in detail


def test_wav_file_in_g_with_units_field_finds_the_planet(
        client: httpx.Client, recordings: dict[str, Recorded], tmp_path: Path) -> None:
    """A float WAV stores its rate but not its units: in g, with `units=g` it reads the same
    accelerations (m/s^2) and finds planet 2 (declared speed: a WAV has one channel here)."""
    accel, _, gearset = planet2(recordings)
    path = tmp_path / "rig.wav"
    wavfile.write(path, int(SAMPLE_RATE_HZ), (accel / 9.80665).astype(np.float32))
    r = diagnose(client, path, gearset, units="g")
    assert r.status_code == 200, r.text
    assert r.json()["attributions"][0]["source"] == "planet"


def test_semicolon_text_with_its_own_header_finds_the_planet(
        client: httpx.Client, recordings: dict[str, Recorded], tmp_path: Path) -> None:
    """Delimited text as a logger exports it (semicolons, time in s, own column names) is a
    recording: the acceleration column chosen by name, the rate from the time column."""
    accel, tacho, gearset = planet2(recordings)
    t = np.arange(accel.size) / SAMPLE_RATE_HZ
    path = tmp_path / "logger.txt"
    np.savetxt(path, np.column_stack([t, accel, tacho]), delimiter=";", fmt="%.9g",
               header="Time;Accel;Tacho", comments="")
    r = diagnose(client, path, gearset, channel="Accel", tachometer_channel="Tacho")
    assert r.status_code == 200, r.text
    top = r.json()["attributions"][0]
    assert (top["source"], top["planet"]) == ("planet", 2)


@pytest.mark.parametrize("rate", ["fast", "-12000", "0", "nan"])
def test_sample_rate_field_that_is_no_positive_number_is_refused_422(
        client: httpx.Client, recordings: dict[str, Recorded], tmp_path: Path,
        rate: str) -> None:
    """The rate sets every frequency of the analysis: one that is no positive number is refused
    before any work, naming the field and what it takes."""
    accel, _, gearset = planet2(recordings)
    path = tmp_path / "rig.mat"
    savemat(path, {"DE_accel": accel})
    r = diagnose(client, path, gearset, sample_rate_hz=rate)
    assert r.status_code == 422
    assert "`sample_rate_hz`" in r.json()["detail"] and "positive number" in r.json()["detail"]


def test_prose_text_is_still_refused_415(client: httpx.Client) -> None:
    """Text without a row of numbers is no recording in any format read: 415, as before."""
    r = client.post("/v1/diagnoses", files={"file": ("notes.txt", b"planet 2 looked fine\n")})
    assert r.status_code == 415
