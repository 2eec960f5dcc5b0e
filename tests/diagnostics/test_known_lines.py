"""Known lines of the rest of the machine: the speed chain, and what they take out of the evidence."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from diagnostics.diagnosis import diagnose, gear_context
from diagnostics.errors import InputError, InsufficientDataError
from diagnostics.kinematics import GearSet
from diagnostics.known_lines import MachineDescription, known_lines, shaft_speeds
from diagnostics.recordings.recording import Recording
from tests.diagnostics.independent_records import independent_record

#: The paper's 80/30/140, ring fixed: the carrier turns 80/220 of the sun.
PAPER = GearSet(sun_teeth=80, planet_teeth=30, ring_teeth=140, n_planets=4, fixed="ring")
#: A planet line of 80/30/140: H_m + H_p/c - 1 = 140 + 14/3 - 1 carrier orders.
PLANET_LINE_ORDER = 140.0 + 14.0 / 3.0 - 1.0


def machine(**tables) -> MachineDescription:
    return MachineDescription.model_validate(tables)


def labels(lines) -> dict[str, float]:
    return {line.label: line.order for line in lines}


def test_a_parallel_output_stage_meshes_at_its_inner_tooth_count_in_carrier_orders() -> None:
    """A pinion of Z teeth on the carrier shaft meshes Z times per carrier turn: its mesh is
    order Z (and its harmonics l Z), and the wheel it drives turns Z/Z' of the carrier."""
    m = machine(stages=[{"kind": "parallel", "name": "wheel", "place": "output",
                         "inner_teeth": 23, "outer_teeth": 71}])
    got = labels(known_lines(m, PAPER, (5.0, 5.0), 500.0))
    assert got["wheel mesh"] == pytest.approx(23.0)
    assert got["3x wheel mesh"] == pytest.approx(69.0)
    assert float(shaft_speeds(m, PAPER)["wheel"]) == pytest.approx(80 / 220 * 23 / 71)


def test_a_parallel_input_stage_turns_the_motor_shaft_faster_than_the_sun() -> None:
    """An input stage listed from the set outward, 20 teeth on the sun shaft meshing with 60 on
    the motor's: the motor turns a third of the sun, and the mesh comes 20 times per sun turn,
    20 x 220/80 carrier orders."""
    m = machine(stages=[{"kind": "parallel", "name": "motor", "place": "input",
                         "inner_teeth": 20, "outer_teeth": 60}])
    got = labels(known_lines(m, PAPER, (5.0, 5.0), 500.0))
    assert got["motor mesh"] == pytest.approx(20 * 220 / 80)
    assert float(shaft_speeds(m, PAPER)["motor"]) == pytest.approx(1 / 3)


def test_a_second_planetary_stage_follows_willis_and_spreads_by_its_own_carrier() -> None:
    """A ring-fixed second stage driven by its sun on the first carrier: its carrier turns
    Z_s/(Z_s+Z_r) of its sun and its mesh is Z_s Z_r/(Z_s+Z_r) per sun turn; its planet-pass
    window puts its healthy lines at l f_mesh + k f_c2, |k| < 2N (orders of the first carrier,
    which drives the second sun)."""
    m = machine(stages=[{"kind": "planetary", "name": "second", "place": "output",
                         "sun_teeth": 21, "planet_teeth": 18, "ring_teeth": 57,
                         "n_planets": 3, "fixed": "ring", "inner": "sun"}])
    got = labels(known_lines(m, PAPER, (5.0, 5.0), 500.0))
    mesh, carrier2 = 21 * 57 / 78, 21 / 78
    assert got["second mesh"] == pytest.approx(mesh)
    assert got["second mesh + 5 f_c"] == pytest.approx(mesh + 5 * carrier2)
    assert "second mesh + 6 f_c" not in got
    # Per unit speed of the first set's input, the sun: its carrier turns 80/220 of it.
    assert float(shaft_speeds(m, PAPER)["second"]) == pytest.approx(80 / 220 * carrier2)


def test_a_line_of_fixed_frequency_is_known_over_the_orders_the_speed_sweeps() -> None:
    """The mains do not follow the shaft: at 4.9-5.1 carrier rev/s a 50 Hz line lies anywhere
    in 50/5.1 .. 50/4.9 carrier orders of an order-tracked record."""
    m = machine(known_lines={"line_frequency_hz": 50.0, "line_harmonics": 2})
    first = next(x for x in known_lines(m, PAPER, (4.9, 5.1), 500.0)
                 if x.label.startswith("line"))
    assert (first.order_lo, first.order_hi) == pytest.approx((50 / 5.1, 50 / 4.9))


def test_a_bearing_order_is_scaled_from_its_shaft_to_the_reference_shaft() -> None:
    """A BPFO of 3.585 per sun turn is 3.585 x 220/80 carrier orders (the sun turns 220/80
    carrier revolutions)."""
    m = machine(known_lines={"bearings": [{"name": "sun BPFO", "shaft": "sun", "order": 3.585,
                                           "harmonics": 1}]})
    assert labels(known_lines(m, PAPER, (5.0, 5.0), 500.0))["sun BPFO"] == \
        pytest.approx(3.585 * 220 / 80)


def test_shaft_harmonics_cover_every_turning_shaft_but_no_planet() -> None:
    """Shaft harmonics are the lines of shafts in bearings of the housing; a planet's spin is
    the planet family itself and is never taken out of the evidence."""
    got = labels(known_lines(machine(known_lines={"shaft_harmonics": 2}), PAPER,
                             (5.0, 5.0), 500.0))
    assert set(got) == {"sun shaft", "2x sun shaft", "carrier shaft", "2x carrier shaft"}


@pytest.mark.parametrize(("tables", "key"), [
    ({"known_lines": {"bearings": [{"name": "b", "shaft": "pinion", "order": 3.0}]}},
     "known_lines.bearings.0.shaft"),
    ({"known_lines": {"bearings": [{"name": "b", "order": 3.0, "frequency_hz": 9.0}]}},
     "known_lines.bearings.0.frequency_hz"),
    ({"stages": [{"kind": "planetary", "name": "s2", "place": "output", "sun_teeth": 21,
                  "planet_teeth": 18, "ring_teeth": 57, "n_planets": 3, "fixed": "ring",
                  "inner": "ring"}]}, "stages.0.planetary.inner"),
    ({"stages": [{"kind": "parallel", "name": "sun", "place": "output", "inner_teeth": 2,
                  "outer_teeth": 3}]}, "stages.0.name"),
    ({"known_lines": {"shaft_harmonic": 3}}, "known_lines.shaft_harmonic"),
])
def test_a_bad_machine_description_names_its_key(tables: dict, key: str) -> None:
    """Each mistake in the machine description is refused before any analysis, naming the key."""
    rec, base = independent_record()
    with pytest.raises(InputError) as err:
        gear_context(rec, {**base, **tables}, "g.toml")
    assert err.value.where == f"g.toml.{key}"


def _with_stray_line(order: float, amplitude: float) -> tuple[Recording, dict]:
    """A healthy 80/30/140 record with one carrier-locked line at ``order`` carrier orders: what
    a bearing on the carrier shaft or another stage makes, off the healthy grid."""
    rec, tables = independent_record(revs=40.0, seed=3)
    carrier_hz = 400.0 / 140.0
    t = np.arange(rec.acceleration_m_s2.size) / rec.sample_rate_hz
    rms = float(np.std(rec.acceleration_m_s2))
    x = rec.acceleration_m_s2 + amplitude * rms * np.cos(2 * math.pi * order * carrier_hz * t)
    return dataclasses.replace(rec, acceleration_m_s2=x), tables


def test_an_unexplained_line_on_a_planet_candidate_reads_as_a_planet_fault() -> None:
    """The control of the next test: one strong line at H_m + H_p/c - 1 is planet evidence when
    nothing declared explains it."""
    rec, tables = _with_stray_line(PLANET_LINE_ORDER, 0.05)
    report = diagnose(rec, gear_context(rec, tables)).report
    assert [a.source for a in report.attributions] == ["planet"]


def test_a_declared_line_on_a_planet_candidate_is_labelled_and_never_evidence() -> None:
    """The same line declared as a bearing defect order of the carrier shaft: the candidate it
    falls on is explained, takes no part in the detection, and the report lists the known line
    with what it explains."""
    rec, tables = _with_stray_line(PLANET_LINE_ORDER, 0.05)
    tables = {**tables, "known_lines": {"bearings": [
        {"name": "carrier bearing cage", "shaft": "carrier", "order": PLANET_LINE_ORDER,
         "harmonics": 1}]}}
    report = diagnose(rec, gear_context(rec, tables)).report
    assert report.healthy
    known = [k for k in report.known_lines if k.label == "carrier bearing cage"]
    assert len(known) == 1 and known[0].snr_db > 20.0
    assert any(e.startswith("planet: H_m + H_p/c - 1") for e in known[0].explains)


def test_nothing_declared_leaves_the_report_without_known_lines() -> None:
    """Without [[stages]] or [known_lines] nothing is known: the analysis is the plain one."""
    rec, tables = independent_record()
    assert diagnose(rec, gear_context(rec, tables)).report.known_lines == ()


def test_the_plot_marks_every_known_line_in_its_window() -> None:
    """The annotated spectrum shows a person why a strong line did not count: each declared line
    in the plotted window is drawn, dotted, across the axes."""
    from diagnostics.plot import plot_diagnosis

    rec, tables = _with_stray_line(PLANET_LINE_ORDER, 0.05)
    tables = {**tables, "known_lines": {"bearings": [
        {"name": "carrier bearing cage", "shaft": "carrier", "order": PLANET_LINE_ORDER,
         "harmonics": 1}]}}
    fig = plot_diagnosis(diagnose(rec, gear_context(rec, tables)))
    marks = [c for c in fig.axes[0].collections if c.get_gid() == "known-lines"]
    assert len(marks) == 1
    assert marks[0].get_segments()[0][0][0] == pytest.approx(PLANET_LINE_ORDER, abs=1e-5)


def _another_stage_only() -> tuple[Recording, dict]:
    """A record with the 80/30/140 set's tachometer but, for vibration, only noise and one strong
    line at carrier order 140: the mesh of a 140-tooth pinion on the carrier shaft, not the
    planetary set's (whose planet-pass lines 136 and 144 are absent)."""
    rec, tables = independent_record(revs=40.0, seed=5)
    carrier_hz = 400.0 / 140.0
    t = np.arange(rec.acceleration_m_s2.size) / rec.sample_rate_hz
    noise = np.random.default_rng(5).normal(0.0, 0.01, t.size)
    x = noise + np.cos(2 * math.pi * 140.0 * carrier_hz * t)
    return dataclasses.replace(rec, acceleration_m_s2=x), tables


def test_one_undeclared_strong_line_on_the_mesh_order_passes_for_the_mesh() -> None:
    """The control of the next test: a 60 dB line on the expected mesh order is read as the set's
    mesh (one line 40 dB over the floor suffices when the planet-pass lines are weak)."""
    rec, tables = _another_stage_only()
    diagnose(rec, gear_context(rec, tables))


def test_another_stage_s_mesh_on_the_mesh_order_is_not_taken_for_the_set_s_mesh() -> None:
    """Declared, the pinion's mesh explains the line at 140: it is not read as evidence that the
    planetary set is there, and the record, which shows none of the set's own lines, is
    refused."""
    rec, tables = _another_stage_only()
    tables = {**tables, "stages": [{"kind": "parallel", "name": "pinion", "place": "output",
                                    "inner_teeth": 140, "outer_teeth": 31}]}
    with pytest.raises(InsufficientDataError, match="no mesh line"):
        diagnose(rec, gear_context(rec, tables))
