"""The declared facts (tachometer shaft and pulse count, speed, gear set, baseline) checked
against the record, on records of the independent generator (``bench/independent_generator.py``).

80/30/140 with 4 equally spaced planets, ring fixed, 400 Hz mesh (carrier 2.857 rev/s, input
8.0 rev/s = (1 + Z_r/Z_s) times the carrier), 30 carrier revolutions at 20 kHz.
"""

from __future__ import annotations

import pytest

from diagnostics.diagnosis import diagnose, gear_context
from diagnostics.errors import InputError, InsufficientDataError
from tests.diagnostics.independent_records import independent_record


def _tables_without(tables: dict, *keys: str) -> dict:
    sensor = {k: v for k, v in tables["sensor"].items() if k not in keys}
    return {**tables, "sensor": sensor}


def test_input_tachometer_declared_gives_the_faulty_member():
    """A pulse on the input shaft turns 1 + Z_r/Z_s = 2.75 times per carrier turn: scaled by
    that ratio it gives the carrier angle, and the planet's family stands where it should."""
    rec, tables = independent_record(fault="planet:2", tach="input")
    report = diagnose(rec, gear_context(rec, tables)).report
    assert [a.source for a in report.attributions] == ["planet"]
    assert report.record.speed_source == "tachometer"


def test_input_tachometer_does_not_name_a_planet():
    """An input pulse comes back at other carrier angles (2.75 input turns per carrier turn), so
    it does not say where planet 1 is: no planet may be named from it."""
    rec, tables = independent_record(fault="planet:2", tach="input")
    report = diagnose(rec, gear_context(rec, tables)).report
    assert report.attributions[0].planet is None


def test_input_tachometer_taken_for_a_carrier_one_is_refused_naming_the_input_shaft():
    """Read as a carrier pulse, the input pulses give 2.75 times the declared carrier speed: the
    refusal says the two agree with the tachometer on the input shaft."""
    rec, tables = independent_record(fault="planet:2", tach="input")
    tables = _tables_without(tables, "tachometer_shaft")
    with pytest.raises(InputError, match='tachometer_shaft = "input"') as err:
        diagnose(rec, gear_context(rec, tables))
    assert "7.857 rev/s" in err.value.reason and "2.857 rev/s" in err.value.reason


def test_sixty_pulse_encoder_declared_is_diagnosed():
    """60 pulses per carrier turn: the angle is 1/60 revolution per pulse, the speed the declared
    one, and the sample rate (20 kHz for a 140 mesh order at 2.86 rev/s) is plenty."""
    rec, tables = independent_record(fault="planet:2", tach="carrier", ppr=60)
    report = diagnose(rec, gear_context(rec, tables)).report
    assert [a.source for a in report.attributions] == ["planet"]
    assert abs(report.record.revolutions - 29.0) < 1.0


def test_sixty_pulse_encoder_undeclared_names_the_pulse_count_not_the_sample_rate():
    """Read as one pulse per turn, a 60-pulse encoder gives 60 times the declared speed: the
    message is about the pulse count (it used to be a sample-rate refusal)."""
    rec, tables = independent_record(fault="planet:2", tach="carrier", ppr=60)
    tables = _tables_without(tables, "tachometer_pulses_per_revolution")
    with pytest.raises(InputError, match="tachometer_pulses_per_revolution = 60") as err:
        diagnose(rec, gear_context(rec, tables))
    assert "sample rate" not in err.value.reason


def test_tachometer_on_the_held_ring_is_refused_where_it_is_declared():
    """The held ring does not turn and gives no pulses: a declaration that it does is a mistake
    in the gear-set file, named by its key."""
    rec, tables = independent_record(tach="carrier")
    tables = {**tables, "sensor": {**tables["sensor"], "tachometer_shaft": "ring"}}
    with pytest.raises(InputError) as err:
        gear_context(rec, tables, "g.toml")
    assert err.value.where == "g.toml.sensor.tachometer_shaft"


def test_output_names_the_carrier_of_a_ring_fixed_set():
    """With the ring held the sun drives in and the carrier drives out."""
    rec, tables = independent_record(tach="carrier")
    tables = {**tables, "sensor": {**tables["sensor"], "tachometer_shaft": "output"}}
    assert gear_context(rec, tables).tachometer_member == "carrier"


def test_declared_speed_two_percent_off_a_tachometer_is_noted():
    """2 % between the pulses and the declared speed is within what a rounded declaration gives:
    the tachometer's speed is used, and the report says by how much the two differ."""
    rec, tables = independent_record(fault="planet:2", tach="carrier")
    tables = {**tables, "operating": {"mesh_frequency_hz": 400.0 * 1.02}}
    report = diagnose(rec, gear_context(rec, tables)).report
    assert any("-1.96 %" in w and "tachometer's speed is used" in w for w in report.warnings)
    assert [a.source for a in report.attributions] == ["planet"]


# --- the speed without a tachometer ---------------------------------------------------------
def test_declared_speed_two_and_a_half_percent_off_is_corrected_from_the_mesh_lines():
    """Declared 2.5 % fast, the orders would put the planet's family 3.5 orders off; the mesh
    lines 136/140/144 (80/30/140 in phase) fix the speed, the fault is found, and the report
    says what was corrected (2.857 rev/s from 2.929: -2.44 %)."""
    rec, tables = independent_record(fault="planet:2", tach=None, declared_mesh_hz=410.0)
    report = diagnose(rec, gear_context(rec, tables)).report
    assert [a.source for a in report.attributions] == ["planet"]
    assert report.record.speed_source == "declared"
    assert report.record.speed_hz == pytest.approx(400.0 / 140.0, rel=1e-4)
    assert any("corrected to 2.8571 rev/s (-2.44 %" in w for w in report.warnings)


def test_declared_speed_half_again_too_high_is_refused_with_the_speed_the_record_shows():
    """50 % off is no rounding: no mesh line is where the declared speed puts them, so nothing
    is attributed (it used to crash in the energy detector), and the refusal names the speed at
    which the set's lines do stand (the record's 400 Hz mesh)."""
    rec, tables = independent_record(fault="planet:2", tach=None, declared_mesh_hz=600.0)
    with pytest.raises(InsufficientDataError, match="no mesh line") as err:
        diagnose(rec, gear_context(rec, tables))
    assert "mesh_frequency_hz = 400" in err.value.reason


def test_a_one_percent_drift_is_tracked_from_the_mesh_line():
    """1 % of linear drift sweeps the 400 Hz mesh line over 4 Hz (40 bins of a 10 s record):
    tracked from the ridge of that line, the planet's family is whole again."""
    rec, tables = independent_record(fault="planet:2", tach=None, drift=0.01)
    report = diagnose(rec, gear_context(rec, tables)).report
    assert [a.source for a in report.attributions] == ["planet"]
    assert report.record.speed_method.startswith("tracked from the mesh line")


def test_a_healthy_record_with_drift_stays_healthy():
    """The drift smears the grid lines of a constant-speed tracking into false sidebands; the
    tracked angle keeps them on their whole orders."""
    rec, tables = independent_record(fault="healthy", tach=None, drift=0.01, snr_db=10.0)
    assert diagnose(rec, gear_context(rec, tables)).report.attributions == ()


def test_a_small_drift_no_longer_hides_a_sun_run_out():
    """The issue's reproducer: 48/30/108, 6 planets, 22 revolutions, 0.2 % drift: taken as a
    constant speed the sun's family (23 dB) was lost; tracked, it is found."""
    rec, tables = independent_record((48, 30, 108), 6, fault="sun", tach=None, revs=22,
                                     drift=0.002, snr_db=24.0, mesh_hz=600.0)
    report = diagnose(rec, gear_context(rec, tables)).report
    assert [a.source for a in report.attributions] == ["sun"]


# --- facts against each other ---------------------------------------------------------------
def test_a_declared_gear_set_the_record_contradicts_is_refused_with_the_mesh_order_it_shows():
    """79/31/141 declared at 400 Hz on an 80/30/140 record: the tachometer measures 2.857 rev/s,
    at which 400 Hz is mesh order 140, not 141 (the sequentially phased 79/31/141 would show the
    same lines 136/140/144, so only the speed tells the sets apart)."""
    rec, tables = independent_record(fault="planet:2", tach="carrier")
    tables["gearset"].update(sun_teeth=79, planet_teeth=31, ring_teeth=141)
    with pytest.raises(InputError, match="is mesh order 140.00") as err:
        diagnose(rec, gear_context(rec, tables))
    assert "a set of mesh order 140 would agree" in err.value.reason


def test_a_declared_gear_set_contradicted_without_a_tachometer_is_refused_too():
    """Without a tachometer the mesh lines' pattern gives the speed (2.857 rev/s, 0.7 % off the
    declared set's 2.837), at which the declared mesh frequency is order 140."""
    rec, tables = independent_record(fault="planet:2", tach=None)
    tables["gearset"].update(sun_teeth=79, planet_teeth=31, ring_teeth=141)
    with pytest.raises(InputError, match="is mesh order 140.00"):
        diagnose(rec, gear_context(rec, tables))


def test_a_baseline_with_another_declared_gear_set_is_refused_naming_the_baseline():
    """A baseline is judged against the record line by line: of another gearbox it would move
    every line; the refusal names the baseline."""
    rec, tables = independent_record(fault="ring", tach="carrier")
    base, base_tables = independent_record((60, 20, 100), 4, tach="carrier", seed=2,
                                           source="base.csv")
    with pytest.raises(InputError, match="baseline's gear set") as err:
        diagnose(rec, gear_context(rec, tables), base, gear_context(base, base_tables))
    assert err.value.where == "base.csv"


def test_a_baseline_of_another_gearbox_declared_as_the_record_s_is_refused_naming_it():
    """A 60/20/100 baseline given the record's 80/30/140 facts: its pulses give 4.0 rev/s where
    the declared carrier turns at 2.857 (the same 400 Hz mesh), so it is refused."""
    rec, tables = independent_record(fault="ring", tach="carrier")
    base, _ = independent_record((60, 20, 100), 4, tach="carrier", seed=2, source="base.csv")
    with pytest.raises(InputError) as err:
        diagnose(rec, gear_context(rec, tables), base)
    assert err.value.where == "base.csv"


def test_a_baseline_at_another_speed_is_refused_naming_the_baseline():
    """The same gearbox 10 % faster: its grid lines change with the speed (load, transfer
    path), so it is no baseline for the held ring's lines."""
    rec, tables = independent_record(fault="ring", tach="carrier")
    base, base_tables = independent_record(tach="carrier", mesh_hz=440.0, seed=2,
                                           source="base.csv")
    with pytest.raises(InputError, match=r"\+10.0 %") as err:
        diagnose(rec, gear_context(rec, tables), base, gear_context(base, base_tables))
    assert err.value.where == "base.csv"


def test_a_record_whose_mesh_is_too_weak_to_carry_sidebands_judges_no_member():
    """At -22 dB broadband SNR the 80/30/140 mesh lines still stand 20 dB over the off-grid
    floor (the machine is there: no refusal) but under 29.5 dB over their band's median, where
    a family could be read: a planet run-out of 30 % AM goes unseen, and the report must say
    that no member could be judged rather than a bare healthy."""
    rec, tables = independent_record(snr_db=-22.0, fault="planet:2", am=0.3)
    report = diagnose(rec, gear_context(rec, tables)).report
    assert report.attributions == ()
    assert {u.member for u in report.unjudged} == {"sun", "ring", "planet"}
    assert any("no mesh harmonic" in u.reason for u in report.unjudged)
    assert report.healthy_qualification is not None
