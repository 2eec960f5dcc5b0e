"""Diagnosis of simulator recordings: attribution, honest ambiguity, and record checks.

Three gear sets: the paper's example (80/30/140, equally spaced, ring fixed), its experimental set
(73/26/125, unequally spaced, ring fixed) and a sun-fixed set (41/19/79). Records run ~30 carrier
revolutions at 10 rev/s so that the families are resolved (the resolution check) and the tests
stay fast; noise is added at 30 dB SNR unless FM alone is simulated (see there why).
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from typing import Any

import numpy as np
import pytest

from diagnostics.attribution.families import FamilyAnalysis, MemberOrders, family_evidence
from diagnostics.diagnosis import (
    TrackedRecord,
    attribute,
    check_record_length,
    diagnose,
    gear_context,
    reference_angle,
    track_orders,
)
from diagnostics.errors import InputError, InsufficientDataError
from diagnostics.orders.tachometer import ShaftAngle
from diagnostics.recordings.recording import Recording
from diagnostics.settings import DiagnosisSettings
from simulator.recording import simulate_recording
from simulator.scenario import scenario_from_dict

GEARSETS: dict[str, dict[str, Any]] = {
    "paper": {"gearset": {"sun_teeth": 80, "planet_teeth": 30, "ring_teeth": 140, "n_planets": 4,
                          "fixed": "ring", "pressure_angle_deg": 22.5},
              "operating": {"mesh_frequency_hz": 1400.0, "sun_torque_nm": 500.0}},
    "experiment": {"gearset": {"sun_teeth": 73, "planet_teeth": 26, "ring_teeth": 125,
                               "planet_angles_deg": [0, 90.909, 180, 270.909], "fixed": "ring",
                               "pressure_angle_deg": 22.5},
                   "operating": {"mesh_frequency_hz": 1250.0, "sun_torque_nm": 400.0}},
    "sun-fixed": {"gearset": {"sun_teeth": 41, "planet_teeth": 19, "ring_teeth": 79,
                              "n_planets": 4, "fixed": "sun", "pressure_angle_deg": 22.5},
                  "operating": {"mesh_frequency_hz": 410.0, "sun_torque_nm": 500.0}},
}
CARRIER_HZ = 10.0
REVOLUTIONS = 30
SNR_30_DB = 10 ** (-30 / 20)


@functools.cache
def clean_record(gearset: str, faults: tuple = (), tachometer: bool = True,
                 revolutions: int = REVOLUTIONS, sample_rate_hz: float = 12_000.0) -> Recording:
    base = GEARSETS[gearset]
    scenario = scenario_from_dict({
        **base, "model": {"convention": "physical", "fm_form": "phase"},
        "faults": [dict(f) for f in faults],
        "sensor": {"sample_rate_hz": sample_rate_hz, "duration_s": revolutions / CARRIER_HZ,
                   "tachometer": tachometer, "s_sun": 0.0, "s_ring": 1.0}})
    return simulate_recording(scenario)


def fault(member: str, planet: int | None = None, runout_um: float = 20.0,
          modulation: str = "am+fm") -> tuple:
    items = {"member": member, "runout_um": runout_um, "modulation": modulation}
    if planet is not None:
        items["planet"] = planet
    return tuple(sorted(items.items()))


def noisy(record: Recording, seed: int, snr: float = SNR_30_DB) -> Recording:
    """The record with white noise at the given amplitude ratio (RMS of the mean-free signal)."""
    x = record.acceleration_m_s2
    rms = float(np.std(x))
    rng = np.random.default_rng(seed)
    return Recording(record.sample_rate_hz, record.start_time_s, x + rng.normal(0, snr * rms, x.size),
                     record.tachometer_v, {}, record.scenario, record.ground_truth, None, "memory")


def run(gearset: str, faults: tuple = (), *, seed: int = 1, tachometer: bool = True,
        snr: float | None = SNR_30_DB, baseline: Recording | None = None):
    rec = clean_record(gearset, faults, tachometer)
    if snr is not None:
        rec = noisy(rec, seed, snr)
    return diagnose(rec, gear_context(rec), baseline).report


def sources(report) -> list[str]:
    return [a.source for a in report.attributions]


def single_faults() -> list:
    cases = []
    for name, table in GEARSETS.items():
        n = table["gearset"].get("n_planets") or len(table["gearset"]["planet_angles_deg"])
        free = [m for m in ("sun", "ring") if m != table["gearset"]["fixed"]]
        for modulation in ("am", "am+fm"):
            for m in free:
                cases.append(pytest.param(name, fault(m, modulation=modulation),
                                          id=f"{name}-{m}-{modulation}"))
            for p in range(1, n + 1):
                cases.append(pytest.param(name, fault("planet", p, modulation=modulation),
                                          id=f"{name}-planet{p}-{modulation}"))
    return cases


@pytest.mark.parametrize("gearset", list(GEARSETS))
def test_healthy_records_are_healthy(gearset: str) -> None:
    """No run-out, no line off the healthy grid l H_m + k: nothing may be attributed."""
    report = run(gearset)
    assert report.attributions == () and report.healthy


@pytest.mark.parametrize(("gearset", "the_fault"), single_faults())
def test_single_fault_is_attributed_to_its_member(gearset: str, the_fault: tuple) -> None:
    """A 20 um run-out puts its member's family H_m +/- n H_x/c + k well above a 30 dB noise."""
    report = run(gearset, (the_fault,))
    truth = dict(the_fault)
    assert sources(report) == [truth["member"]]
    top = report.attributions[0]
    if truth["member"] == "planet":
        assert top.planet == truth["planet"]
    assert top.confidence > 0.9 and top.evidence


@pytest.mark.parametrize(("gearset", "member", "planet"), [
    ("paper", "sun", None), ("paper", "planet", 2), ("experiment", "planet", 3),
    ("sun-fixed", "planet", 2)])
def test_fm_only_fault_is_attributed_and_called_fm(gearset: str, member: str,
                                                   planet: int | None) -> None:
    """FM of a 20 um run-out moves the mesh phase by ~2.5 mrad: its sidebands sit ~58 dB under the
    mesh line, so they are shown on a clean record; their envelope is imaginary: FM."""
    report = run(gearset, (fault(member, planet, modulation="fm"),), snr=None)
    assert sources(report) == [member]
    assert report.attributions[0].modulation == "fm"


@pytest.mark.parametrize("gearset", ["paper", "experiment", "sun-fixed"])
def test_am_only_fault_is_called_am(gearset: str) -> None:
    """AM multiplies the mesh line by a real envelope: the family projects on its real part."""
    report = run(gearset, (fault("planet", 1, modulation="am"),))
    assert report.attributions[0].modulation == "am"


@pytest.mark.parametrize(("gearset", "pair"), [
    ("paper", (fault("sun"), fault("planet", 3))),
    ("experiment", (fault("sun"), fault("planet", 2))),
    ("sun-fixed", (fault("ring"), fault("planet", 1))),
    ("sun-fixed", (fault("ring"), fault("planet", 4, runout_um=10.0))),
])
def test_two_faults_on_different_members_are_both_attributed(gearset: str, pair: tuple) -> None:
    """Off resonance the AM of two errors superposes (Fig. 8): both families stand out."""
    report = run(gearset, pair)
    assert sorted(sources(report)) == sorted(dict(f)["member"] for f in pair)
    planet = next(a for a in report.attributions if a.source == "planet")
    assert planet.planet == next(dict(f)["planet"] for f in pair if dict(f)["member"] == "planet")


def test_held_member_runout_cannot_be_judged_without_a_baseline() -> None:
    """H_r/c = 1 with the ring fixed: a ring run-out moves no line to a new order, so the report
    must say it cannot judge the ring rather than guess."""
    report = run("paper", (fault("ring"),))
    assert "ring" not in sources(report)
    assert any("ring" in a and "baseline" in a for a in report.ambiguities)
    ring = next(f for f in report.families if f.member == "ring")
    assert not ring.judgeable
    assert [u.member for u in report.unjudged] == ["ring"]
    assert report.judged_members == ("sun", "planet")


def test_held_member_runout_is_found_against_a_baseline() -> None:
    """Against a healthy record of the same gearbox the ring run-out shows as changed grid lines.

    Both at 50 dB: most of a 20 um held-ring run-out's change is 0.4 % of every line alike, no
    different from another load, and taken out; its change of the lines' shape (7e-4 of the mesh
    line) is under the line noise of a 30 dB record."""
    snr = 10 ** (-50 / 20)
    baseline = noisy(clean_record("paper"), seed=99, snr=snr)
    report = run("paper", (fault("ring"),), baseline=baseline, snr=snr)
    assert sources(report) == ["ring"]
    assert report.attributions[0].method == "baseline-change"


def test_healthy_record_against_its_baseline_stays_healthy() -> None:
    """Two healthy records of one gearbox differ only by noise: no change is reported."""
    baseline = noisy(clean_record("paper"), seed=99)
    assert run("paper", baseline=baseline).attributions == ()


def test_planet_is_null_without_a_tachometer() -> None:
    """A declared speed gives no carrier angle origin: the faulty planet cannot be named."""
    report = run("paper", (fault("planet", 2),), tachometer=False)
    assert sources(report) == ["planet"] and report.attributions[0].planet is None
    assert report.record.speed_source == "declared"


COINCIDING = {"gearset": {"sun_teeth": 31, "planet_teeth": 31, "ring_teeth": 89, "n_planets": 4,
                          "fixed": "ring", "pressure_angle_deg": 22.5},
              "operating": {"mesh_frequency_hz": 890.0, "sun_torque_nm": 500.0}}


@pytest.fixture(scope="module")
def coinciding_gearset():
    GEARSETS["coinciding"] = COINCIDING
    yield "coinciding"
    GEARSETS.pop("coinciding")


@pytest.mark.filterwarnings("ignore::diagnostics.kinematics.GeometryWarning")
def test_coinciding_families_are_reported_ambiguous(coinciding_gearset: str) -> None:
    """Z_s = Z_p gives H_s/c = H_p/c (Section 3.1): without a tachometer a planet run-out cannot be
    told from a sun run-out, and the report says so: a split, each attribution naming the other
    member, each at half the probability that the family is a run-out's (one fault of one of
    two members)."""
    report = run(coinciding_gearset, (fault("planet", 1),), tachometer=False)
    assert set(sources(report)) == {"sun", "planet"}
    assert any("coincide" in a for a in report.ambiguities)
    assert {a.source: a.coincides_with for a in report.attributions} == {
        "sun": ("planet",), "planet": ("sun",)}
    # One fault of one of two members: each is faulty with half the family's probability.
    assert all(a.decided_by is None and 0.4 < a.confidence <= 0.5 for a in report.attributions)
    assert all(a.score_log10_p_noise < -10 for a in report.attributions)


@pytest.mark.filterwarnings("ignore::diagnostics.kinematics.GeometryWarning")
def test_coinciding_families_are_told_apart_by_the_planet_pass_windows(
        coinciding_gearset: str) -> None:
    """With a tachometer a planet run-out lives in one planet's window, a sun run-out in all."""
    planet = run(coinciding_gearset, (fault("planet", 1),))
    sun = run(coinciding_gearset, (fault("sun"),))
    assert sources(planet) == ["planet"] and planet.attributions[0].planet == 1
    assert sources(sun) == ["sun"]


def test_families_closer_than_the_record_resolves_coincide_in_it() -> None:
    """Sun (0.75) and planet (0.667) families 1/12 order apart, closer than the 1/8 order bin of
    8 revolutions: they coincide in this record, with the 24 revolutions of Hann that would
    separate them said, and the planet-pass windows still put a planet run-out on its planet."""
    rec = simulate_recording(scenario_from_dict({
        **GEARSETS["paper"], "model": {"convention": "physical", "fm_form": "phase"},
        "faults": [dict(fault("planet", 1))],
        "sensor": {"sample_rate_hz": 12_000.0, "duration_s": 8 / CARRIER_HZ, "tachometer": True,
                   "s_sun": 0.0, "s_ring": 1.0}}))
    report = diagnose(rec, gear_context(rec)).report
    assert any("sun and planet sideband families are 0.0833 orders apart" in w
               and "24 (" in w for w in report.warnings)
    assert any("coincide" in a and "in this record" in a for a in report.ambiguities)
    assert sources(report) == ["planet"] and report.attributions[0].planet == 1
    assert report.attributions[0].coincides_with == ("sun",)


def test_a_record_that_resolves_no_family_from_the_grid_is_refused_with_the_length_needed(
        ) -> None:
    """In 2 revolutions (half-order bins) the sun's 0.25 and the planet's 0.333 orders from the
    grid are both within a bin of its far stronger lines: nothing can be judged."""
    rec = clean_record("paper", revolutions=2)
    with pytest.raises(InsufficientDataError, match=r"healthy grid and planet .* needs 6 .*s at"):
        diagnose(rec, gear_context(rec))


def test_a_slightly_short_record_is_diagnosed_with_a_warning() -> None:
    """Between half and all of the needed revolutions: analysed, but the user is told."""
    rec = clean_record("paper", revolutions=20)
    report = diagnose(rec, gear_context(rec)).report
    assert any("needs" in w for w in report.warnings)


def test_too_coarse_a_sample_rate_is_refused() -> None:
    """At 3 kHz the mesh order 140 at 10 rev/s (1.4 kHz) and its sidebands do not fit."""
    rec = clean_record("paper", sample_rate_hz=12_000.0)
    coarse = Recording(3000.0, 0.0, rec.acceleration_m_s2[::4], rec.tachometer_v[::4], {},
                       rec.scenario, rec.ground_truth, None, "memory")
    with pytest.raises(InsufficientDataError, match="sample rate .* at least"):
        diagnose(coarse, gear_context(coarse))


def test_no_speed_information_is_refused() -> None:
    """No tachometer and no declared speed: nothing ties the record to the carrier."""
    rec = clean_record("paper", tachometer=False)
    tables = {"gearset": GEARSETS["paper"]["gearset"]}
    with pytest.raises(InputError, match="no speed information"):
        diagnose(rec, gear_context(rec, tables))


def test_a_clipped_record_is_flagged() -> None:
    """Samples stuck at the rails mean a saturated amplifier: the report warns."""
    rec = clean_record("paper")
    x = rec.acceleration_m_s2
    limit = 0.6 * np.abs(x).max()
    clipped = Recording(rec.sample_rate_hz, 0.0, np.clip(x, -limit, limit), rec.tachometer_v, {},
                        rec.scenario, rec.ground_truth, None, "memory")
    report = diagnose(clipped, gear_context(clipped)).report
    assert any("clipped" in w for w in report.warnings)


def test_a_record_without_its_gear_set_asks_for_one() -> None:
    """A bare CSV carries no gear set: the message says which tables are needed, in the
    library's words (no command-line flag: an HTTP user has none), and names the input to
    supply so that each front end can add its own wording."""
    rec = clean_record("paper")
    bare = Recording(rec.sample_rate_hz, 0.0, rec.acceleration_m_s2, rec.tachometer_v)
    with pytest.raises(InputError, match=r"no gear set.*\[gearset\].*\[operating\]") as info:
        gear_context(bare)
    assert info.value.supply == "gearset" and "--" not in str(info.value)



@pytest.mark.parametrize("offset", ["abc", "30", True, float("nan"), [30.0]],
                         ids=["text", "number-as-text", "boolean", "nan", "list"])
def test_a_planet1_offset_that_is_no_number_names_its_key(offset: object) -> None:
    """``[sensor].planet1_offset_deg`` places the planets in the transducer's view: a value that
    is not a finite number (a ValueError out of ``float()`` before, or a string silently read as
    a number) is bad input naming the file, the table and the key."""
    rec = clean_record("paper")
    tables = {**rec.scenario, "sensor": {"planet1_offset_deg": offset}}
    with pytest.raises(InputError, match=r"number \(given ") as info:
        gear_context(rec, tables, "gears.toml")
    assert info.value.where == "gears.toml.sensor.planet1_offset_deg"


@pytest.mark.parametrize(("tachometer", "key"), [
    ({"member": "shaft"}, "member"),
    ({"member": "carrier", "pulses_per_revolution": "1"}, "pulses_per_revolution"),
    ({"member": "carrier", "pulses_per_revolution": 0}, "pulses_per_revolution"),
], ids=["unknown-member", "count-as-text", "no-pulses"])
def test_a_tachometer_ground_truth_on_no_member_is_a_bad_file(tachometer: dict,
                                                             key: str) -> None:
    """The ground truth a file carries says which shaft its pulse sits on and how often it
    fires; a value that names no member or no whole count (a KeyError or ValueError deep in the
    speed scaling before) is bad input naming the record and the key."""
    rec = clean_record("paper")
    bad = dataclasses.replace(rec, source="run.mcap",
                              ground_truth={**rec.ground_truth, "tachometer": tachometer})
    with pytest.raises(InputError) as info:
        gear_context(bad)
    assert info.value.where == f"run.mcap.ground_truth.tachometer.{key}"

def test_report_holds_the_contract_fields() -> None:
    """The JSON report has every field the contract names."""
    report = run("paper", (fault("planet", 1),)).model_dump(mode="json")
    assert set(report["record"]) >= {"format", "sample_rate_hz", "duration_s",
                                     "carrier_revolutions", "speed_source"}
    assert set(report["orders"]) >= {"mesh", "sun", "ring", "planet", "planet_pass"}
    assert set(report["attributions"][0]) >= {"source", "planet", "confidence", "modulation",
                                              "evidence"}
    assert set(report["attributions"][0]["evidence"][0]) >= {"order", "family", "amplitude",
                                                             "snr_db"}
    assert set(report["indicators"]) >= {"rms", "kurtosis", "crest_factor", "fm0", "fm4", "m6a",
                                         "m8a", "energy_ratio"}
    assert isinstance(report["ambiguities"], list) and isinstance(report["warnings"], list)


# --- bad input: one clean message naming the record ------------------------------------------
PAPER_TABLES = {"gearset": GEARSETS["paper"]["gearset"], "operating": GEARSETS["paper"]["operating"]}


def bare_record(x: np.ndarray, source: str, sample_rate_hz: float = 12_000.0) -> Recording:
    """A CSV-like record: acceleration only, no gear set, named by its file."""
    return Recording(sample_rate_hz, 0.0, x, None, {}, None, None, source, "csv")


def test_a_record_of_zeros_is_refused_in_one_line_naming_it() -> None:
    """An all-zero channel (a dead sensor or an unplugged cable) holds no vibration: it is
    refused before any analysis, without a numerical warning on the way, and the message names
    the file so that a user running many records knows which one."""
    rec = bare_record(np.zeros(60_000), "zeros.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InsufficientDataError,
                           match=r"^zeros\.csv: the acceleration channel is constant \(every "
                                 r"sample = 0 m/s\^2\)"):
            diagnose(rec, gear_context(rec, PAPER_TABLES))


def test_a_two_sample_record_is_refused_naming_it_and_the_length_needed() -> None:
    """Two samples are not one carrier revolution: the message names the file and says how long
    one revolution lasts at the declared speed (1/10 rev/s = 0.1 s)."""
    rec = bare_record(np.array([1.0, 2.0]), "two.csv")
    with pytest.raises(InsufficientDataError,
                       match=r"^two\.csv: the record has 2 samples .*0\.1 s at 10 rev/s"):
        diagnose(rec, gear_context(rec, PAPER_TABLES))


def test_no_speed_information_asks_for_the_operating_table() -> None:
    """Without a tachometer nor [operating], the library names the keys, not a flag, and says
    the gear-set input is what to supply."""
    rec = clean_record("paper", tachometer=False)
    tables = {"gearset": GEARSETS["paper"]["gearset"]}
    with pytest.raises(InputError, match="operating.mesh_frequency_hz") as info:
        diagnose(rec, gear_context(rec, tables))
    assert info.value.supply == "gearset" and "--" not in str(info.value)


# --- the report -------------------------------------------------------------------------------
def test_revolutions_are_those_of_the_reference_shaft() -> None:
    """3 s at 10 carrier rev/s hold 30 carrier revolutions: the report gives them as the
    reference shaft's revolutions and, the carrier turning, as carrier revolutions too."""
    record = run("paper").record
    assert record.reference_shaft == "carrier"
    assert record.revolutions == record.carrier_revolutions == REVOLUTIONS


def test_a_held_carrier_reports_input_revolutions_not_zero() -> None:
    """With the carrier held the reference shaft is the input (the sun): its revolutions are
    reported, while carrier_revolutions stays 0 as the contract has it."""
    gearset = {"sun_teeth": 41, "planet_teeth": 19, "ring_teeth": 79, "n_planets": 4,
               "fixed": "carrier", "pressure_angle_deg": 22.5}
    scenario = scenario_from_dict({
        "gearset": gearset, "operating": {"input_speed_rpm": 600.0, "sun_torque_nm": 500.0},
        "model": {"convention": "physical", "fm_form": "phase"},
        "sensor": {"sample_rate_hz": 12_000.0, "duration_s": 3.0, "tachometer": True,
                   "s_sun": 0.0, "s_ring": 1.0}})
    rec = simulate_recording(scenario)
    record = diagnose(rec, gear_context(rec)).report.record
    assert record.reference_shaft == "sun" and record.carrier_revolutions == 0.0
    assert record.revolutions == pytest.approx(30.0, abs=1.0)     # 10 rev/s for 3 s


def test_the_held_member_ambiguity_names_no_command_line_flag() -> None:
    """Report content is read by CLI and HTTP users alike: it asks for a baseline record in words."""
    report = run("paper")
    held = [a for a in report.ambiguities if "(the held member)" in a]
    assert held and held[0].endswith("a baseline record of the same gearbox")
    assert "--" not in held[0]


# --- stages and settings ----------------------------------------------------------------------
def test_the_stages_give_typed_results() -> None:
    """Each stage returns a dataclass of named fields: the angle, the tracked record with its
    warnings, the family analysis, the attributions."""
    rec = noisy(clean_record("paper", (fault("planet", 2),)), seed=1)
    ctx = gear_context(rec)
    angle = reference_angle(rec, ctx)
    assert isinstance(angle, ShaftAngle) and angle.source == "tachometer"
    tracked = track_orders(rec, angle, ctx.gearset)
    assert isinstance(tracked, TrackedRecord) and tracked.signal.revolutions == REVOLUTIONS
    orders = MemberOrders.of(ctx.gearset)
    assert check_record_length(tracked, orders, rec.source) == ()
    analysis = family_evidence(tracked.signal, orders)
    assert isinstance(analysis, FamilyAnalysis) and analysis.families["planet"].detected
    found = attribute(analysis, tracked, ctx)
    assert [(a.source, a.planet) for a in found.attributions] == [("planet", 2)]


def test_settings_reach_the_stages() -> None:
    """The thresholds are the settings', not the code's: asked to name a planet only when its
    window holds 100 times the runner-up's energy, the diagnosis still attributes the planet
    run-out but names no planet (planet 2 holds about 3 times its neighbours' share)."""
    rec = noisy(clean_record("paper", (fault("planet", 2),)), seed=1)
    default = diagnose(rec, gear_context(rec)).report.attributions
    doubting = diagnose(rec, gear_context(rec),
                        settings=DiagnosisSettings(planet_share_factor=100.0)).report.attributions
    assert [(a.source, a.planet) for a in default] == [("planet", 2)]
    assert [(a.source, a.planet) for a in doubting] == [("planet", None)]
