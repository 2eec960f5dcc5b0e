"""Scenario files: every bad input names its key and says what would work."""

from __future__ import annotations

import copy
import importlib
from pathlib import Path

import pytest

import simulator
from diagnostics.errors import InputError
from simulator.parameters import resolve_physics
from simulator.recording import MAX_SAMPLES, check_record
from simulator.scenario import load_scenario, read_tables, scenario_from_dict
from tests.simulator.conftest import PAPER_FIG04, paper_fig04_dict, scenario_with


def broken(mutate) -> dict:
    data = copy.deepcopy(paper_fig04_dict())
    mutate(data)
    return data


def test_contract_example_loads() -> None:
    """The contract's complete example is a valid scenario, its explicit AM table intact."""
    s = load_scenario(PAPER_FIG04)
    assert s.gearset.n_planets == 4 and s.faults[0].am.beta == pytest.approx(0.034)
    assert s.model.convention == "paper" and s.sensor.duration_s == pytest.approx(8.4)


@pytest.mark.parametrize(("mutate", "key", "hint"), [
    (lambda d: d["gearset"].update(sun_teeth=-80), "gearset.sun_teeth", "greater than 0"),
    (lambda d: d["gearset"].update(sun_teeth=81), "gearset.planet_angles_deg", "nearest allowed"),
    (lambda d: d["faults"][0].update(member="moon"), "faults.0.member", "'sun', 'ring' or 'planet'"),
    (lambda d: d["gearset"].pop("ring_teeth"), "gearset.ring_teeth", "missing"),
    (lambda d: d["sensor"].update(sample_rate_hz=0), "sensor.sample_rate_hz", "greater than 0"),
    (lambda d: d["model"].update(convention="mirror"), "model.convention", "'physical' or 'paper'"),
    (lambda d: d["model"].update(fm_form="linear"), "model.fm_form", "'phase' or 'paper'"),
    (lambda d: d["faults"][0].update(planet=9), "faults[0].planet", "1..4"),
    (lambda d: d["physics"].update(mesh_stifness_sp_n_per_m=1e8), "physics.mesh_stifness_sp_n_per_m",
     "unknown key"),
    (lambda d: d.pop("operating"), "[operating]", "missing"),
    (lambda d: d["sensor"].update(seed=-1), "sensor.seed", "greater than or equal to 0"),
    (lambda d: d["gearset"].update(sun_teeth="80"), "gearset.sun_teeth", "valid integer (given '80')"),
    (lambda d: d["model"].update(tooth_separation="yes"), "model.tooth_separation",
     "valid boolean (given 'yes')"),
    (lambda d: d["sensor"].update(noise_rms_m_s2=float("nan")), "sensor.noise_rms_m_s2", "finite"),
    (lambda d: d["operating"].update(mesh_frequency_hz=float("inf")), "operating.mesh_frequency_hz",
     "finite"),
    (lambda d: d["sensor"].update(tachometer_shaft="hub"), "sensor.tachometer_shaft",
     "'input' or 'output'"),
    (lambda d: d["sensor"].update(tachometer_pulses_per_revolution=0),
     "sensor.tachometer_pulses_per_revolution", "greater than or equal to 1"),
    (lambda d: d["sensor"].update(tachometer_pulses_per_revolution="60"),
     "sensor.tachometer_pulses_per_revolution", "valid integer (given '60')"),
    (lambda d: d["sensor"].update(planet1_offset_deg="30"), "sensor.planet1_offset_deg",
     "valid number"),
], ids=["negative-teeth", "angles-vs-teeth", "unknown-member", "missing-key", "zero-rate",
        "unknown-convention", "unknown-fm-form", "no-such-planet", "misspelt-key",
        "missing-table", "negative-seed", "string-teeth", "string-bool", "nan", "inf",
        "unknown-shaft", "zero-pulses", "string-pulses", "string-offset"])
def test_bad_scenario_names_key_and_remedy(mutate, key: str, hint: str) -> None:
    """A user must see which key is wrong and what would be accepted."""
    with pytest.raises(InputError) as err:
        scenario_from_dict(broken(mutate))
    assert key in str(err.value) and hint in str(err.value)


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    """Errors read from a file are prefixed with its path, so batch users can find it."""
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER_FIG04.read_text().replace("sample_rate_hz = 20000.0", "sample_rate_hz = 0"))
    with pytest.raises(InputError, match=r"bad\.toml: sensor\.sample_rate_hz"):
        load_scenario(bad)


def test_unparsable_toml_says_so(tmp_path: Path) -> None:
    """A syntax error is reported as such, with the file name."""
    bad = tmp_path / "broken.toml"
    bad.write_text("[gearset\nsun_teeth = 3")
    with pytest.raises(InputError, match="broken.toml: not valid TOML"):
        load_scenario(bad)


def test_missing_file_says_what_to_give(tmp_path: Path) -> None:
    """A wrong path is not a crash: it says no such file."""
    with pytest.raises(InputError, match="no such file"):
        load_scenario(tmp_path / "nope.toml")


def test_integers_and_arrays_are_taken_for_reals_and_tuples() -> None:
    """Strict types still read what TOML and JSON write: 500 for 500.0 and arrays for tuples."""
    s = scenario_with(operating={"sun_torque_nm": 500}, sensor={"s_ring": [1, 1, 1, 1]})
    assert s.operating.sun_torque_nm == 500.0 and s.sensor.s_ring == (1.0, 1.0, 1.0, 1.0)


def test_binary_file_names_its_first_bad_byte(tmp_path: Path) -> None:
    """A binary file handed over as a scenario is not text: the first non-UTF-8 byte is named
    (0x89, the first byte of a PNG, after 10 + 15 bytes of text)."""
    bad = tmp_path / "image.toml"
    bad.write_bytes(b"[gearset]\nsun_teeth = 80\n\x89PNG")
    with pytest.raises(InputError, match=r"image\.toml: not a text file: byte 0x89 at offset 25"):
        load_scenario(bad)


def test_tables_read_from_bytes_name_their_source() -> None:
    """Bytes (an upload) parse like a file, and errors call them by the name given."""
    assert read_tables(PAPER_FIG04.read_bytes())["gearset"]["ring_teeth"] == 140
    with pytest.raises(InputError, match="upload.toml: not valid TOML"):
        read_tables(b"[gearset", name="upload.toml")


def test_stiffness_variation_larger_than_its_mean_is_refused() -> None:
    """k-bar + sum_l k^(l) sin(...) of Eq. (13) turns negative when the variations exceed the mean:
    a mesh that pushes the teeth apart is not a gear."""
    s = scenario_with(physics={"mesh_stiffness_variation_sp_n_per_m": 6e8})
    with pytest.raises(InputError, match=r"physics\.mesh_stiffness_variation_sp_n_per_m: .*negative"):
        resolve_physics(s.gearset, s.physics, s.model.harmonics)


def test_stiffness_variations_count_over_all_harmonics() -> None:
    """Two harmonics of 3e8 N/m each swing the stiffness by 6e8 N/m, more than its 5.5e8 N/m mean."""
    s = scenario_with(model={"harmonics": 2},
                      physics={"mesh_stiffness_variation_rp_n_per_m": [3e8, 3e8]})
    with pytest.raises(InputError, match="mesh_stiffness_variation_rp_n_per_m"):
        check_record(s)


@pytest.mark.parametrize("duration", [float("nan"), float("inf"), 1e6, 0.0, -1.0])
def test_duration_override_must_be_a_record_length(duration: float) -> None:
    """--duration is checked like [sensor].duration_s: finite, in (0, 3600] s; the error asks the
    caller's duration input to be fixed (supply), not a key of the file."""
    with pytest.raises(InputError, match="0 < duration <= 3600 s") as err:
        check_record(scenario_with(), duration)
    assert err.value.supply == "duration"


def test_mesh_above_the_recorded_band_is_refused() -> None:
    """At 1 kHz the output keeps 0.4 f_s = 400 Hz, below the 400 Hz mesh frequency plus its first
    sidebands (planet pass 4 f_c and the planet's rotation f_m/30): the record would not hold the
    mesh line, and the message gives the rate that would."""
    speeds_top = 400.0 + 4 * 400.0 / 140 + 400.0 / 30
    with pytest.raises(InputError, match="sensor.sample_rate_hz") as err:
        check_record(scenario_with(sensor={"sample_rate_hz": 1000.0}))
    assert f"sample_rate_hz >= {speeds_top / 0.4:.4g}" in str(err.value)


def test_one_hertz_sample_rate_is_refused() -> None:
    """A 1 Hz sample rate records nothing of a gearbox (it was a ValueError of the integrator)."""
    with pytest.raises(InputError, match="0.4 f_s = 0.4 Hz"):
        check_record(scenario_with(sensor={"sample_rate_hz": 1.0}))


def test_absurd_speed_states_the_highest_that_works() -> None:
    """1e9 rpm puts the mesh frequency at 8.5e8 Hz, far above any record: the error says the
    highest input speed the sample rate allows."""
    s = scenario_with(operating={"mesh_frequency_hz": None, "input_speed_rpm": 1e9})
    with pytest.raises(InputError, match=r"operating\.input_speed_rpm <= \d+"):
        check_record(s)


def test_tachometer_pulse_too_short_to_record_is_refused() -> None:
    """A held carrier puts the tachometer on the 25-tooth sun: at 15000 rpm (250 Hz) its pulse,
    high for 5 % of a revolution (200 us), is shorter than two 125 us edges at 20 kHz, while the
    6.25 kHz mesh is still in band. The limit is 0.05/(2 x 125 us) = 200 Hz."""
    s = scenario_with(gearset={"sun_teeth": 25, "planet_teeth": 32, "ring_teeth": 89,
                               "planet_angles_deg": None, "n_planets": 3, "fixed": "carrier"},
                      operating={"mesh_frequency_hz": None, "input_speed_rpm": 15000.0},
                      faults=[])
    with pytest.raises(InputError, match="at most 200 Hz; give input_speed_rpm <= 1.2e"):
        check_record(s)
    no_tacho = scenario_with(s.to_json_dict(), sensor={"tachometer": False})
    assert check_record(no_tacho) == round(no_tacho.sensor.duration_s * 20000.0)


def test_the_contracts_planet1_offset_deg_is_a_scenario_key() -> None:
    """The contract names ``[sensor] planet1_offset_deg`` in scenario files (0 as simulated):
    a scenario may give it, and a record is made of it."""
    s = scenario_with(sensor={"planet1_offset_deg": 137.0})
    assert s.sensor.planet1_offset_deg == 137.0
    assert check_record(s) == round(s.sensor.duration_s * s.sensor.sample_rate_hz)


@pytest.mark.parametrize(("fixed", "shaft", "turning"), [
    ("ring", "ring", '"input" (the sun), "output" (the carrier), "planet"'),
    ("sun", "sun", '"input" (the ring), "output" (the carrier), "planet"'),
    ("carrier", "carrier", '"input" (the sun), "output" (the ring), "planet"'),
])
def test_tachometer_on_the_held_member_is_refused_naming_the_shafts_that_turn(
        fixed: str, shaft: str, turning: str) -> None:
    """The held member does not turn and gives no pulses: a tachometer there is refused by its
    key, with the shafts it could be on."""
    with pytest.raises(InputError) as err:
        scenario_with(gearset={"fixed": fixed}, sensor={"tachometer_shaft": shaft})
    assert err.value.where == "sensor.tachometer_shaft"
    assert f"gearset.fixed = {fixed!r}" in err.value.reason and turning in err.value.reason


def test_encoder_pulses_too_fast_for_the_sample_rate_are_refused_with_their_rate() -> None:
    """1000 pulses per carrier turn at 2.857 Hz come at 2857 Hz; an encoder is high half of its
    pitch and each half must last two 125 us edges at 20 kHz: at most 0.5/(2 x 125 us) =
    2000 Hz, so 700 pulses per turn would do."""
    s = scenario_with(sensor={"tachometer_pulses_per_revolution": 1000})
    with pytest.raises(InputError) as err:
        check_record(s)
    assert err.value.where == "sensor.tachometer_pulses_per_revolution"
    assert "come at 2857 Hz" in err.value.reason and "at most 2000 Hz" in err.value.reason
    assert "tachometer_pulses_per_revolution <= 700" in err.value.reason
    assert check_record(scenario_with(sensor={"tachometer_pulses_per_revolution": 700})) > 0


def test_input_shaft_pulses_are_checked_at_the_input_speed() -> None:
    """On the sun of a ring-fixed 80/30/140 set at 400 Hz mesh (7.857 Hz), a 300-pulse encoder
    comes at 2357 Hz, over the 2000 Hz limit at 20 kHz, while on the carrier (2.857 Hz, 857 Hz)
    it is fine: the rate is that of the shaft the tachometer is on."""
    on_carrier = scenario_with(sensor={"tachometer_pulses_per_revolution": 300})
    assert check_record(on_carrier) > 0
    with pytest.raises(InputError, match="come at 2357 Hz"):
        check_record(scenario_with(sensor={"tachometer_pulses_per_revolution": 300,
                                           "tachometer_shaft": "input"}))


def test_record_too_large_to_hold_is_refused() -> None:
    """3600 s at 1 MHz is within each key's range but 3.6e9 samples (about 1 TB in memory): the
    message gives the limit, the reason and the longest record at that rate."""
    s = scenario_with(sensor={"sample_rate_hz": 1e6, "duration_s": 3600.0})
    with pytest.raises(InputError, match=r"over the limit of 2e\+07: .*memory") as err:
        check_record(s)
    assert f"duration_s <= {MAX_SAMPLES / 1e6:.4g} s" in str(err.value)


def test_simulator_exports_its_public_names() -> None:
    """Every name of simulator.__all__ resolves, to the object of its defining module."""
    for name in simulator.__all__:
        value = getattr(simulator, name)
        module = importlib.import_module(value.__module__)
        assert getattr(module, name) is value
