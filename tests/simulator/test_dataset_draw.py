"""Drawing a dataset's recordings: each from the spec, the seed and its index alone; impossible
gear sets redrawn; exactly the asked share healthy; fault kinds by weight."""

from __future__ import annotations

import tomllib
from collections import Counter

import pytest

from diagnostics.errors import InputError
from simulator.dataset import dataset_spec_from_dict, draw_recording
from simulator.dataset.manifest import manifest_row
from simulator.recording import ground_truth, simulate_recording
from tests.conftest import SMALL_SPEC


def _spec(text: str = SMALL_SPEC, **dataset: object):
    data = tomllib.loads(text)
    data["dataset"].update(dataset)
    return dataset_spec_from_dict(data)


def test_a_recording_depends_on_its_index_alone() -> None:
    """Drawing recording 7 alone, after the others, or after the others in reverse order gives
    the same scenario: nothing but the spec, the seed and the index enters a draw."""
    spec = _spec()
    alone = draw_recording(spec, 7)
    forward = [draw_recording(spec, i) for i in range(12)]
    backward = [draw_recording(spec, i) for i in reversed(range(12))][::-1]
    assert alone.key == forward[7].key == backward[7].key
    assert [d.key for d in forward] == [d.key for d in backward]
    assert alone.drawn == forward[7].drawn


def test_another_seed_draws_other_recordings() -> None:
    """The seed enters every draw: a different seed gives different scenarios."""
    a = [draw_recording(_spec(), i).key for i in range(12)]
    b = [draw_recording(_spec(seed=8), i).key for i in range(12)]
    assert not set(a) & set(b)


@pytest.mark.parametrize(("count", "fraction"), [(12, 0.25), (10, 0.33), (7, 0.0), (5, 1.0)])
def test_exactly_round_count_times_healthy_fraction_are_healthy(count: int,
                                                                fraction: float) -> None:
    """The contract's rule: exactly round(count * healthy_fraction) healthy recordings, whose
    scenarios carry no fault; every other one carries exactly one."""
    spec = _spec(count=count, healthy_fraction=fraction)
    draws = [draw_recording(spec, i) for i in range(count)]
    assert sum(d.healthy for d in draws) == round(count * fraction)
    for d in draws:
        assert len(d.scenario.faults) == (0 if d.healthy else 1)


def test_impossible_gear_sets_are_redrawn() -> None:
    """Sun teeth 20-60 with planets 17-30 and N in {3, 4, 5}: most combinations break the
    assembly condition (Z_s + Z_r)/N whole, with Z_r = Z_s + 2 Z_p, so many first draws are
    impossible. Every recording still gets an assemblable set, after more than one attempt for
    some of them."""
    text = SMALL_SPEC.replace("{choice = [40, 48]}", "{range = [20, 60]}").replace(
        "{range = [17, 22]}", "{range = [17, 30]}").replace("{choice = [3, 4]}",
                                                            "{choice = [3, 4, 5]}")
    spec = _spec(text, count=40)
    draws = [draw_recording(spec, i) for i in range(40)]
    assert all(d.error is None for d in draws)
    for d in draws:
        gs = d.scenario.gearset
        assert gs.ring_teeth == gs.sun_teeth + 2 * gs.planet_teeth
        assert (gs.sun_teeth + gs.ring_teeth) % gs.n_planets == 0
    assert max(d.attempts for d in draws) > 1
    assert {d.scenario.gearset.n_planets for d in draws} == {3, 4, 5}


def test_a_draw_that_never_succeeds_is_a_failed_recording() -> None:
    """Five planets around a 41-tooth sun with 20-tooth planets never assemble ((41 + 81)/5 is
    not whole): after max_attempts the recording is failed with the reason, not an exception."""
    text = SMALL_SPEC.replace("{choice = [40, 48]}", "41").replace(
        "{range = [17, 22]}", "20").replace("{choice = [3, 4]}", "5")
    draw = draw_recording(_spec(text, max_attempts=5), 0)
    assert draw.scenario is None and draw.attempts == 5
    assert "no possible gear set in 5 draws" in draw.error and "n_planets" in draw.error


def test_planet_any_is_among_the_drawn_sets_planets() -> None:
    """planet = "any" is drawn uniformly among the drawn gear set's planets: 1..N, each seen."""
    spec = _spec(count=60, healthy_fraction=0.0)
    seen = Counter()
    for i in range(60):
        d = draw_recording(spec, i)
        fault = d.scenario.faults[0]
        if fault.member == "planet":
            assert 1 <= fault.planet <= d.scenario.gearset.n_planets
            seen[fault.planet] += 1
    assert set(seen) == {1, 2, 3, 4}


def test_fault_kinds_follow_their_weights() -> None:
    """Weights 2 and 1: about two planet faults for each sun or ring fault (300 draws; the
    binomial standard deviation of the planet share is 2.7 %)."""
    spec = _spec(count=300, healthy_fraction=0.0)
    kinds = Counter(draw_recording(spec, i).drawn["fault.kind"] for i in range(300))
    assert abs(kinds[0] / 300 - 2 / 3) < 4 * (2 / 9 / 300) ** 0.5


def test_draws_stay_in_their_sets_and_keep_their_types() -> None:
    """An integer range draws whole numbers within both ends, a real range reals within it, a
    choice one of its items; the drawn values are recorded under their dotted keys."""
    spec = _spec(count=30)
    for i in range(30):
        drawn = draw_recording(spec, i).drawn
        assert drawn["gearset.sun_teeth"] in (40, 48)
        assert isinstance(drawn["gearset.planet_teeth"], int)
        assert 17 <= drawn["gearset.planet_teeth"] <= 22
        assert isinstance(drawn["operating.mesh_frequency_hz"], float)
        assert 200.0 <= drawn["operating.mesh_frequency_hz"] <= 300.0


def test_a_recording_outside_the_dataset_is_refused() -> None:
    """Index 12 of a 12-recording dataset does not exist."""
    with pytest.raises(InputError, match="not in a dataset of 12"):
        draw_recording(_spec(), 12)


WHOLE_TABLE = SMALL_SPEC.replace("""[gearset]
sun_teeth = {choice = [40, 48]}
planet_teeth = {range = [17, 22]}
n_planets = {choice = [3, 4]}
""", """[gearset]
choice = [
    {sun_teeth = 80, planet_teeth = 30, ring_teeth = 140, n_planets = 4},
    {sun_teeth = 73, planet_teeth = 26, ring_teeth = 125, planet_angles_deg = [0.0, 90.909, 180.0, 270.909]},
]
""")


def test_a_whole_table_can_be_drawn() -> None:
    """gearset = {choice = [table, table]}: each recording gets one of the two published sets
    whole, and the manifest's drawn values say which (``gearset.choice``)."""
    spec = _spec(WHOLE_TABLE, count=20)
    for i in range(20):
        d = draw_recording(spec, i)
        k = d.drawn["gearset.choice"]
        assert d.scenario.gearset.sun_teeth == (80, 73)[k]
    assert {draw_recording(spec, i).drawn["gearset.choice"] for i in range(20)} == {0, 1}


def test_a_bad_value_inside_a_drawn_table_names_its_item() -> None:
    """A bad value in the second item of a whole-table choice is named with the item's index."""
    with pytest.raises(InputError, match=r"gearset\.choice\[1\]\.ring_teeth"):
        _spec(WHOLE_TABLE.replace("ring_teeth = 125", "ring_teeth = -125"))


TACHOMETERS = SMALL_SPEC.replace("noise_rms_m_s2 = {range = [0.0, 0.02]}\n", """\
noise_rms_m_s2 = {range = [0.0, 0.02]}
tachometer_shaft = {choice = ["carrier", "input"]}
tachometer_pulses_per_revolution = {choice = [1, 8]}
planet1_offset_deg = {range = [0.0, 360.0]}
""")


def test_drawn_tachometers_reach_the_manifest_and_the_ground_truth() -> None:
    """The tachometer's shaft, pulse count and offset are [sensor] values like any other: each
    drawn value is in the manifest row and in the record's ground truth, the shaft as the
    member it is ("input" of a ring-fixed set is the sun), so a dataset can hold input-shaft
    tachometers, encoders and pulses at random carrier angles."""
    spec = _spec(TACHOMETERS, count=12)
    draws = [draw_recording(spec, i) for i in range(12)]
    for d in draws:
        member = {"carrier": "carrier", "input": "sun"}[d.drawn["sensor.tachometer_shaft"]]
        ppr, offset = (d.drawn["sensor.tachometer_pulses_per_revolution"],
                       d.drawn["sensor.planet1_offset_deg"])
        assert 0.0 <= offset <= 360.0
        row = manifest_row(d, f"{d.index:06d}.mcap")
        assert (row["tachometer_member"], row["tachometer_pulses_per_revolution"],
                row["planet1_offset_deg"]) == (member, ppr, offset)
        truth = ground_truth(d.scenario)["tachometer"]
        assert (truth["member"], truth["pulses_per_revolution"],
                truth["planet1_offset_deg"]) == (member, ppr, offset)
    assert {d.drawn["sensor.tachometer_shaft"] for d in draws} == {"carrier", "input"}
    assert {d.drawn["sensor.tachometer_pulses_per_revolution"] for d in draws} == {1, 8}
    record = simulate_recording(draws[0].scenario, duration_s=0.2)
    assert record.ground_truth["tachometer"] == ground_truth(draws[0].scenario)["tachometer"]
