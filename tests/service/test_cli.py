"""The `sidebands` command line: contract formats, round trips through real files, exit codes."""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from diagnostics.errors import InputError
from diagnostics.recordings.file_io import read_recording
from service.cli import build_parser, main, worded
from simulator.recording import simulate_recording
from simulator.scenario import load_scenario
from tests.service.conftest import ENV, EXAMPLE


def test_modes_json_follows_the_contract(capsys: pytest.CaptureFixture[str]) -> None:
    """`modes --json`: ascending distinct frequencies, each typed, rigid-body mode at 0 Hz."""
    assert main(["modes", str(EXAMPLE), "--json"]) == 0
    modes = json.loads(capsys.readouterr().out)["modes"]
    freqs = [m["frequency_hz"] for m in modes]
    assert freqs == sorted(freqs) and freqs[0] == 0.0
    assert {m["type"] for m in modes} <= {"rotational", "translational", "planet", "mixed"}
    assert sum(m["multiplicity"] for m in modes) == 3 * (4 + 3)


@pytest.mark.parametrize("suffix", [".mcap", ".csv"])
def test_simulate_round_trip_gives_back_samples_and_scenario(short_scenario: Path, tmp_path: Path,
                                                             suffix: str) -> None:
    """What `simulate` writes reads back as the in-memory simulation: MCAP to float32 precision,
    CSV to its printed 9 significant digits, the scenario and ground truth intact."""
    out = tmp_path / f"rec{suffix}"
    assert main(["simulate", str(short_scenario), "-o", str(out), "--mesh-forces"]) == 0
    back = read_recording(out)
    expected = simulate_recording(load_scenario(short_scenario), mesh_forces=True)
    rtol = 2.0**-23 if suffix == ".mcap" else 1e-8
    scale = np.abs(expected.acceleration_m_s2).max()
    np.testing.assert_allclose(back.acceleration_m_s2, expected.acceleration_m_s2,
                               rtol=rtol, atol=1e-7 * scale)
    np.testing.assert_allclose(back.mesh_forces_n["rp3"], expected.mesh_forces_n["rp3"], rtol=rtol)
    assert back.scenario == expected.scenario
    assert back.ground_truth["faults"][0]["planet"] == 1
    if suffix == ".csv":
        side = json.loads(out.with_suffix(".json").read_text())
        assert side["scenario"]["gearset"]["ring_teeth"] == 140


def test_bad_scenario_exits_2_with_the_key(tmp_path: Path) -> None:
    """A user error is exit 2 with one line naming the key, and nothing is written."""
    bad = tmp_path / "bad.toml"
    bad.write_text(EXAMPLE.read_text().replace("sample_rate_hz = 20000.0", "sample_rate_hz = -1"))
    out = tmp_path / "never.mcap"
    proc = subprocess.run([sys.executable, "-m", "service.cli", "simulate", str(bad), "-o", str(out)],
                          capture_output=True, text=True, env=ENV)
    assert proc.returncode == 2
    assert "sensor.sample_rate_hz" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_unknown_output_format_exits_2(short_scenario: Path, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    """The format comes from the extension; anything but .csv/.mcap is refused up front."""
    assert main(["simulate", str(short_scenario), "-o", str(tmp_path / "x.wav")]) == 2
    assert ".csv or .mcap" in capsys.readouterr().err


def test_diagnose_json_names_the_faulty_planet(short_scenario: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """End to end on a real MCAP file: `diagnose --json` attributes the planet-1 run-out."""
    rec = tmp_path / "p1.mcap"
    assert main(["simulate", str(short_scenario), "-o", str(rec), "--duration", "8.4"]) == 0
    capsys.readouterr()
    plot = tmp_path / "p1.png"
    assert main(["diagnose", str(rec), "--json", "--plot", str(plot)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["attributions"][0]["source"] == "planet"
    assert report["attributions"][0]["planet"] == 1
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_takes_the_contracts_planet1_offset_and_diagnose_reads_it_back(
        short_scenario: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The contract names ``[sensor] planet1_offset_deg`` in scenario files (simulate refused it):
    with the carrier pulse 137 deg before planet 1, the MCAP's ground truth carries the angle,
    and a ``--gearset`` file of the set alone still gets planet 1 named."""
    scenario = tmp_path / "offset.toml"
    scenario.write_text(short_scenario.read_text().replace(
        "[sensor]\n", "[sensor]\nplanet1_offset_deg = 137.0\n"))
    rec = tmp_path / "offset.mcap"
    assert main(["simulate", str(scenario), "-o", str(rec), "--duration", "8.4"]) == 0
    assert read_recording(rec).ground_truth["tachometer"]["planet1_offset_deg"] == 137.0
    gears = tmp_path / "gears.toml"
    text = short_scenario.read_text()
    gears.write_text(text[:text.index("[model]")])
    capsys.readouterr()
    assert main(["diagnose", str(rec), "--gearset", str(gears), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [(a["source"], a["planet"]) for a in report["attributions"]] == [("planet", 1)]


def test_diagnose_of_a_too_short_record_exits_2(short_scenario: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """A record too short for the order resolution is a user error that says what would work."""
    rec = tmp_path / "short.csv"
    assert main(["simulate", str(short_scenario), "-o", str(rec), "--duration", "2.1"]) == 0
    capsys.readouterr()
    assert main(["diagnose", str(rec)]) == 2
    assert "needs" in capsys.readouterr().err


def test_diagnose_a_missing_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A wrong path is reported, not a traceback."""
    assert main(["diagnose", str(tmp_path / "none.mcap")]) == 2
    assert "none.mcap" in capsys.readouterr().err


# --- bad input: exit 2 and one line that names the file, key or value -------------------------

def one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    """The error a command printed, checked to be one line."""
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.fixture
def binary_toml(tmp_path: Path) -> Path:
    """A file named .toml holding a PNG signature: not UTF-8 from its first byte."""
    path = tmp_path / "picture.toml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n")
    return path


@pytest.mark.parametrize("command", ["modes", "simulate", "diagnose"])
def test_binary_toml_is_refused_naming_the_file(command: str, binary_toml: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """A binary TOML for `modes`, `simulate` or `diagnose --gearset` is bad input (it was a
    UnicodeDecodeError): exit 2, the file named with its first bad byte."""
    argv = {"modes": ["modes", str(binary_toml)],
            "simulate": ["simulate", str(binary_toml), "-o", str(tmp_path / "x.csv")],
            "diagnose": ["diagnose", str(binary_toml), "--gearset", str(binary_toml)]}[command]
    assert main(argv) == 2
    err = one_line_error(capsys)
    assert "picture.toml: not a text file: byte 0x89 at offset 0" in err


def test_negative_seed_names_the_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`seed = -1` was a ValueError of numpy's generator; now the key and the bound are named."""
    bad = tmp_path / "seed.toml"
    bad.write_text(EXAMPLE.read_text().replace("seed = 0", "seed = -1"))
    assert main(["simulate", str(bad), "-o", str(tmp_path / "x.csv")]) == 2
    assert "seed.toml: sensor.seed: Input should be greater than or equal to 0" in one_line_error(capsys)


def test_one_hertz_sample_rate_names_the_rate_that_works(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    """A 1 Hz sample rate cannot hold the 400 Hz mesh: the message gives the lowest rate that can."""
    bad = tmp_path / "slow.toml"
    bad.write_text(EXAMPLE.read_text().replace("sample_rate_hz = 20000.0", "sample_rate_hz = 1.0"))
    assert main(["simulate", str(bad), "-o", str(tmp_path / "x.csv")]) == 2
    err = one_line_error(capsys)
    assert "slow.toml: sensor.sample_rate_hz: 1 Hz does not record" in err and ">= 1062" in err


@pytest.mark.parametrize("duration", ["nan", "inf", "1e6"])
def test_duration_that_is_no_record_length_is_refused(duration: str, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """`--duration nan`/`inf` were ValueError/OverflowError and `1e6` got past the 3600 s cap to a
    1.16 TiB allocation; each is now refused, naming --duration and the cap."""
    out = tmp_path / "x.csv"
    assert main(["simulate", str(EXAMPLE), "-o", str(out), "--duration", duration]) == 2
    err = one_line_error(capsys)
    assert "0 < duration <= 3600 s" in err and "--duration, which overrides [sensor].duration_s" in err
    assert not out.exists()


def test_an_hour_at_one_megahertz_is_refused_with_the_sample_limit(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """3600 s at 1 MHz passes each key's range but asks for 3.6e9 samples: the message gives the
    limit and its reason (memory) instead of a 215 GiB allocation."""
    big = tmp_path / "big.toml"
    big.write_text(EXAMPLE.read_text().replace("sample_rate_hz = 20000.0", "sample_rate_hz = 1e6")
                   .replace("duration_s = 8.4", "duration_s = 3600.0"))
    assert main(["simulate", str(big), "-o", str(tmp_path / "x.mcap")]) == 2
    err = one_line_error(capsys)
    assert "3.6e+09 samples, over the limit of 2e+07" in err and "memory" in err


def test_simulate_checks_its_output_folder_before_simulating(tmp_path: Path) -> None:
    """A missing output folder is reported at once: an hour-long simulation (--duration 3600) would
    otherwise run first and be lost."""
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "service.cli", "simulate", str(EXAMPLE), "-o",
                           str(tmp_path / "missing" / "x.mcap"), "--duration", "3600"],
                          capture_output=True, text=True, timeout=120, env=ENV)
    assert proc.returncode == 2 and time.monotonic() - start < 60
    assert "the folder" in proc.stderr and "does not exist" in proc.stderr


def _read_only_folder(tmp_path: Path) -> Path:
    """A folder this process may not create files in, whoever runs the suite."""
    if os.geteuid() != 0:
        folder = tmp_path / "read-only"
        folder.mkdir(mode=0o555)
        return folder
    # Root writes through any mode bits (CI runs as root), but not into the kernel's sysctl tree.
    if os.path.isdir("/proc/sys") and not os.access("/proc/sys", os.W_OK):
        return Path("/proc/sys")
    pytest.skip("no folder here is read-only to root")


def test_simulate_refuses_a_folder_it_cannot_write(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """A read-only output folder is reported before simulating, with the permission at fault."""
    folder = _read_only_folder(tmp_path)
    assert main(["simulate", str(EXAMPLE), "-o", str(folder / "x.csv")]) == 2
    assert "permission denied" in one_line_error(capsys)


@pytest.mark.parametrize(("plot", "says"), [
    ("missing/out.png", "missing' does not exist; create it"),
    ("out.xyz", "extension '.xyz' names no image format; use one of"),
], ids=["missing-folder", "unknown-extension"])
def test_plot_target_is_checked_before_diagnosing(plot: str, says: str, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """`--plot` into a missing folder or with an extension matplotlib cannot write was a
    FileNotFoundError/ValueError after the diagnosis; now it is refused before the record is even
    read (the record here is not a recording at all)."""
    not_a_record = tmp_path / "notes.csv"
    not_a_record.write_text("not a recording\n")
    assert main(["diagnose", str(not_a_record), "--plot", str(tmp_path / plot)]) == 2
    assert says in one_line_error(capsys)


# --- the command line's own wording -----------------------------------------------------------

@pytest.mark.parametrize(("supply", "flag"), [
    ("gearset", "--gearset FILE.toml"), ("baseline", "--baseline"), ("topic", "--topic"),
    ("axis", "--axis x|y|z"), ("duration", "--duration")])
def test_supplied_input_is_named_by_its_flag(supply: str, flag: str) -> None:
    """Library errors name the input they need by its library name; the CLI adds its flag."""
    text = worded(InputError("the record carries no gear set", "r.csv", supply=supply))
    assert text.startswith("r.csv: the record carries no gear set (") and flag in text


def test_geometry_warning_is_one_line_without_pydantic_internals(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Six 40-tooth planets around a 20-tooth sun overlap: the GeometryWarning reaches the user as
    one line of its own words, not pydantic's file and source line."""
    crowded = tmp_path / "crowded.toml"
    crowded.write_text("[gearset]\nsun_teeth = 20\nplanet_teeth = 40\nring_teeth = 100\n"
                       "n_planets = 6\n[operating]\nmesh_frequency_hz = 400.0\n")
    assert main(["modes", str(crowded)]) == 0
    err = capsys.readouterr().err
    assert err.startswith("sidebands modes: warning: neighbouring planets 60.0 deg apart")
    assert len(err.splitlines()) == 1 and "pydantic" not in err


def test_missing_file_is_reported_before_anything_heavy_is_imported() -> None:
    """`sidebands diagnose missing.csv` took 1.5-3.5 s to say so; the file is checked before numpy,
    pydantic, scipy or numba are imported."""
    code = ("import sys; from service.cli import main; status = main(['diagnose', 'missing.csv']); "
            "print(status, sorted(m for m in ('numpy', 'pydantic', 'scipy', 'numba') "
            "if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV)
    assert proc.stdout.split(None, 1) == ["2", "[]\n"]
    assert "missing.csv: no such file" in proc.stderr


def test_every_command_has_a_description() -> None:
    """`sidebands CMD --help` describes the command (`demo --help` was empty)."""
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, sub in commands.choices.items():
        assert sub.description and len(sub.description) > 40, name
    simulate = commands.choices["simulate"]
    duration = next(a for a in simulate._actions if a.dest == "duration")
    assert "overrides [sensor].duration_s" in duration.help


# --- SIGTERM ----------------------------------------------------------------------------------

def test_sigterm_during_a_write_leaves_no_file_and_exits_143(tmp_path: Path) -> None:
    """SIGTERM while `simulate` writes (seen by its temporary file appearing) ends with exit 143
    and neither the recording nor its temporary file: the handler raises, so the atomic writer's
    clean-up runs as for Ctrl-C. 10 s at 32 kHz with mesh forces is a write of about 0.3 s."""
    scenario = tmp_path / "long.toml"
    scenario.write_text(EXAMPLE.read_text().replace("sample_rate_hz = 20000.0",
                                                    "sample_rate_hz = 32000.0"))
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "service.cli", "simulate", str(scenario), "-o",
                             str(out / "long.mcap"), "--duration", "10", "--mesh-forces"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    deadline = time.monotonic() + 300
    while not any(out.iterdir()):  # the first file to appear is the writer's temporary
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.002)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.strip() == "sidebands simulate: terminated; nothing was written"
    assert list(out.iterdir()) == []


def test_diagnose_a_mat_file_with_channel_rate_and_units(short_scenario: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    """A MATLAB file of the record in g (as acquisition systems store it) and the scenario's
    tables: --channel, --tachometer-channel, --sample-rate and --units make it the same record,
    and the faulty planet is named; without --channel the candidates and the flag are named."""
    import scipy.io

    record = simulate_recording(load_scenario(short_scenario))
    mat = tmp_path / "planet.mat"
    scipy.io.savemat(mat, {"acc": record.acceleration_m_s2[:, None] / 9.80665,
                           "tacho": record.tachometer_v[:, None]})
    assert main(["diagnose", str(mat)]) == 2
    err = one_line_error(capsys)
    assert "0: 'acc'" in err and "1: 'tacho'" in err and "--channel NAME|INDEX" in err
    assert main(["diagnose", str(mat), "--channel", "acc"]) == 2
    assert "--sample-rate HZ" in one_line_error(capsys)
    assert main(["diagnose", str(mat), "--channel", "acc", "--tachometer-channel", "1",
                 "--sample-rate", str(record.sample_rate_hz), "--units", "g", "--gearset",
                 str(short_scenario), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [(a["source"], a["planet"]) for a in report["attributions"]] == [("planet", 1)]
    assert report["record"]["format"] == "mat"


def test_unknown_units_list_the_known_ones(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    """A unit the reader cannot convert names the ones it can, with the flag."""
    path = tmp_path / "x.txt"
    path.write_text("0.5\n1.5\n")
    assert main(["diagnose", str(path), "--sample-rate", "1000", "--units", "furlong"]) == 2
    err = one_line_error(capsys)
    assert "unknown acceleration units 'furlong'" in err and "m/s^2, " in err and "--units" in err


CWRU = Path(__file__).resolve().parents[2].parent / "shared" / "real-data" / "cwru"


@pytest.mark.skipif(not (CWRU / "IR007_0.mat").is_file(),
                    reason=f"the real recordings are not beside the repository ({CWRU})")
def test_a_record_without_the_declared_mesh_exits_2_saying_what_it_shows(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The CWRU bearing rig has no gearbox: declared as a 20/40/100 planetary stage at the motor's
    1797 rpm, the command refuses to attribute (exit 2) and names the lines it found instead."""
    gearset = tmp_path / "box.toml"
    gearset.write_text("[gearset]\nsun_teeth = 20\nplanet_teeth = 40\nring_teeth = 100\n"
                       "n_planets = 3\nfixed = \"ring\"\n[operating]\ninput_speed_rpm = 1797.0\n")
    assert main(["diagnose", str(CWRU / "IR007_0.mat"), "--channel", "X105_DE_time",
                 "--sample-rate", "12000", "--gearset", str(gearset)]) == 2
    err = one_line_error(capsys)
    assert "no mesh line of the declared 20/40/100 set" in err
    assert "strongest lines near the mesh frequency" in err and "no fault is attributed" in err
