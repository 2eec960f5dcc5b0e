"""Dataset specs: every bad value is refused before any work starts, naming its key."""

from __future__ import annotations

import copy
import tomllib
from typing import Any

import pytest

from diagnostics.errors import InputError
from simulator.dataset import DatasetSpec, dataset_spec_from_dict, load_dataset_spec
from tests.conftest import ROOT, SMALL_SPEC


def _spec(**changes: Any) -> dict[str, Any]:
    """The small spec's tables with ``changes`` applied: ``"table.key"`` (``"faults[0].key"``)
    -> value, ``None`` removes the key or table."""
    data = copy.deepcopy(tomllib.loads(SMALL_SPEC))
    for dotted, value in changes.items():
        *parents, last = dotted.split(".")
        node: Any = data
        for part in parents:
            name, _, index = part.partition("[")
            node = node[name] if not index else node[name][int(index.rstrip("]"))]
        if value is None:
            node.pop(last)
        else:
            node[last] = value
    return data


# (changes, the key the error must name)
BAD_VALUES = [
    ({"dataset": None}, "[dataset]"),
    ({"dataset.count": 0}, "dataset.count"),
    ({"dataset.count": 2.5}, "dataset.count"),
    ({"dataset.format": "wav"}, "dataset.format"),
    ({"dataset.healthy_fraction": 1.5}, "dataset.healthy_fraction"),
    ({"dataset.seed": -1}, "dataset.seed"),
    ({"dataset.counts": 3}, "dataset.counts"),
    ({"gearsets": {"sun_teeth": 3}}, "'gearsets'"),
    ({"gearset.sun_teeth": {"range": [48, 40]}}, "gearset.sun_teeth"),
    ({"gearset.sun_teeth": {"choice": []}}, "gearset.sun_teeth"),
    ({"gearset.planet_teeth": {"range": ["17", 22]}}, "gearset.planet_teeth"),
    ({"gearset.planet_teeth": {"range": [17]}}, "gearset.planet_teeth"),
    ({"gearset.planet_teeth": {"range": [17, 22], "choice": [3]}}, "gearset.planet_teeth"),
    ({"gearset.sun_teeth": {"choice": [40, -48]}}, "gearset.sun_teeth"),
    ({"gearset.fixed": {"choice": ["ring", "housing"]}}, "gearset.fixed"),
    ({"gearset.n_planets": {"choice": [0, 3]}}, "gearset.n_planets"),
    ({"gearset.n_planets": 12}, "gearset.n_planets"),         # more planets than ever fit
    ({"gearset.colour": "red"}, "gearset.colour"),
    ({"operating.mesh_frequency_hz": {"range": [-10.0, 300.0]}}, "operating.mesh_frequency_hz"),
    ({"sensor.duration_s": {"range": [0.0, 1.0]}}, "sensor.duration_s"),
    ({"sensor.sample_rate_hz": "fast"}, "sensor.sample_rate_hz"),
    ({"sensor.noise_rms_m_s2": {"range": [0.0, float("inf")]}}, "sensor.noise_rms_m_s2"),
    ({"model": {"convention": {"choice": ["physical", "printed"]}}}, "model.convention"),
    ({"physics": {"sun": {"mass_kg": {"range": [-1.0, 2.0]}}}}, "physics.sun.mass_kg"),
    ({"faults[0].member": {"choice": ["planet", "moon"]}}, "faults[0].member"),
    ({"faults[1].member": "carrier"}, "faults[1].member"),
    ({"faults[0].member": None}, "faults[0].member"),
    ({"faults[0].runout_um": {"range": [-5.0, 10.0]}}, "faults[0].runout_um"),
    ({"faults[0].planet": 0}, "faults[0].planet"),
    ({"faults[0].planet": {"choice": ["any", "first"]}}, "faults[0].planet"),
    ({"faults[0].weight": -1}, "faults[0].weight"),
    ({"faults[1].modulation": {"choice": ["am", "pm"]}}, "faults[1].modulation"),
    ({"faults[1].colour": "red"}, "faults[1].colour"),
    ({"faults": []}, "faults"),                               # faulty recordings, no fault kind
    ({"faults[0].weight": 0, "faults[1].weight": 0}, "faults"),
]


@pytest.mark.parametrize(("changes", "key"), BAD_VALUES,
                         ids=[next(iter(c)) + "=" + repr(next(iter(c.values())))[:24]
                              for c, _ in BAD_VALUES])
def test_every_bad_value_is_refused_naming_its_key(changes: dict[str, Any], key: str) -> None:
    """A bad value (fixed, a choice's item or a range's end), an empty or malformed draw, an
    unknown table, key or member, impossible weights or planets that never fit: an InputError
    naming the key, raised by validation alone, before anything is drawn or simulated."""
    with pytest.raises(InputError) as caught:
        dataset_spec_from_dict(_spec(**changes), "spec.toml")
    assert str(caught.value).startswith("spec.toml")
    assert key in str(caught.value)


def test_the_small_spec_and_the_example_are_valid() -> None:
    """The tests' spec and examples/dataset.toml validate, keeping their draws and options."""
    spec = dataset_spec_from_dict(_spec())
    assert isinstance(spec, DatasetSpec)
    assert spec.dataset.count == 12 and spec.dataset.n_healthy == 3
    assert spec.fault_weights == [2.0, 1.0]
    example = load_dataset_spec(ROOT / "examples" / "dataset.toml")
    assert example.dataset.format == "mcap" and example.template["gearset"]["n_planets"] == {
        "choice": [3, 4, 5]}


def test_planets_off_the_grid_are_not_an_error() -> None:
    """A spec that can draw a gear set off the assembly grid ((Z_s + Z_r)/N not whole) is valid:
    that depends on the combination drawn, and such a draw is redrawn, not refused."""
    spec = dataset_spec_from_dict(_spec(**{"gearset.sun_teeth": 41, "gearset.n_planets": 5}))
    assert spec.template["gearset"]["sun_teeth"] == 41


def test_the_spec_is_immutable() -> None:
    """A validated spec cannot be changed after validation (frozen)."""
    spec = dataset_spec_from_dict(_spec())
    with pytest.raises(Exception):  # noqa: B017 - pydantic's frozen-instance error
        spec.dataset.count = 3  # type: ignore[misc]
