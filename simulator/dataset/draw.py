"""One recording of a dataset, drawn from the spec, the seed and its index alone.

Recording ``i`` of a spec with seed ``s`` is drawn by ``numpy.random.default_rng(SeedSequence([s,
i, a]))`` for attempt ``a = 0, 1, ...``: it depends on nothing else (not on the other recordings,
the order the workers take them in, or how many workers there are), so any recording can be
redrawn alone, on any machine. Which recordings are healthy is fixed once per dataset, by a
permutation drawn from ``SeedSequence([s])``: exactly ``round(count * healthy_fraction)`` of them.

The draw walks the spec's tables in file order and resolves every ``{choice = [...]}`` and
``{range = [lo, hi]}``; a faulty recording then draws one fault kind by weight, resolves its
draws, and a ``planet = "any"`` among the drawn gear set's planets. An *impossible* draw, a gear
set that cannot be assembled (planets off the ``360/(Z_s + Z_r)`` grid, ``(Z_s + Z_r)/N`` not
whole) or whose neighbouring planets' tips overlap, is drawn again with the next attempt, up to
``[dataset] max_attempts`` times. A drawn scenario that is valid but cannot be recorded (the
simulator's :func:`~simulator.recording.check_record` refuses it: a sample rate below the mesh
band, a tachometer pulse too short) is not redrawn: the recording is reported failed, with the
reason, and the others go on.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import warnings
from functools import lru_cache
from typing import Any

import numpy as np

from diagnostics.errors import InputError
from diagnostics.kinematics import GearSet, GeometryWarning
from diagnostics.validation import validated
from simulator.dataset.spec import FAULT_KIND_KEYS, DatasetSpec, is_draw
from simulator.scenario import Scenario, scenario_from_dict

#: Noise seeds drawn for a ``[sensor]`` that gives none: ``[0, NOISE_SEED_LIMIT)``.
NOISE_SEED_LIMIT = 2**31


@dataclasses.dataclass(frozen=True)
class DrawnRecording:
    """One recording's draw.

    Attributes
    ----------
    index : int
        Its index in the dataset, ``0 .. count - 1``.
    healthy : bool
        Drawn without faults.
    scenario : Scenario or None
        The drawn, validated scenario; ``None`` when the draw failed.
    drawn : dict
        Every drawn value by its dotted key (``operating.mesh_frequency_hz``, ``fault.runout_um``,
        ``fault.kind`` the index of the drawn ``[[faults]]`` kind, ``gearset.choice`` the index of
        a drawn whole table), in draw order.
    attempts : int
        Draws tried (1 when the first was possible).
    error : str or None
        Why the recording cannot be made, when it cannot.
    """

    index: int
    healthy: bool
    scenario: Scenario | None
    drawn: dict[str, Any]
    attempts: int
    error: str | None = None

    @property
    def key(self) -> str:
        """SHA-256 of the drawn scenario's JSON: what a complete recording on disk must match."""
        text = json.dumps(None if self.scenario is None else self.scenario.to_json_dict(),
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


@lru_cache(maxsize=8)
def healthy_indices(count: int, n_healthy: int, seed: int) -> frozenset[int]:
    """The indices of the healthy recordings: the first ``n_healthy`` of a seeded permutation."""
    order = np.random.default_rng(np.random.SeedSequence([seed])).permutation(count)
    return frozenset(int(i) for i in order[:n_healthy])


def draw_recording(spec: DatasetSpec, index: int) -> DrawnRecording:
    """Draw recording ``index`` of a dataset (see the module's docstring).

    Parameters
    ----------
    spec : DatasetSpec
    index : int
        ``0 <= index < spec.dataset.count``.

    Returns
    -------
    DrawnRecording
        With ``error`` set, and ``scenario`` ``None``, when no possible gear set was drawn in
        ``max_attempts`` attempts or the drawn scenario cannot be recorded.

    Raises
    ------
    InputError
        ``index`` outside the dataset.
    """
    options = spec.dataset
    if not 0 <= index < options.count:
        raise InputError(f"recording {index} is not in a dataset of {options.count} "
                         f"(indices 0..{options.count - 1})", "index")
    healthy = index in healthy_indices(options.count, options.n_healthy, options.seed)
    last = ""
    for attempt in range(options.max_attempts):
        rng = np.random.default_rng(np.random.SeedSequence([options.seed, index, attempt]))
        drawn: dict[str, Any] = {}
        tables = {name: _resolve(value, rng, drawn, name)
                  for name, value in spec.template.items() if name != "faults"}
        gearset_table = dict(tables["gearset"])
        if "ring_teeth" not in gearset_table:
            gearset_table["ring_teeth"] = (gearset_table.get("sun_teeth", 0)
                                           + 2 * gearset_table.get("planet_teeth", 0))
        tables["gearset"] = gearset_table
        try:
            gearset = _possible_gearset(gearset_table)
        except InputError as exc:
            last = str(exc)
            continue
        sensor = dict(tables.get("sensor", {}))
        if "seed" not in sensor:
            sensor["seed"] = drawn["sensor.seed"] = int(rng.integers(NOISE_SEED_LIMIT))
        tables["sensor"] = sensor
        tables["faults"] = [] if healthy else [_draw_fault(spec, rng, drawn, gearset)]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", GeometryWarning)
                scenario = scenario_from_dict(tables)
            from simulator.recording import check_record

            check_record(scenario)
        except InputError as exc:
            return DrawnRecording(index, healthy, None, drawn, attempt + 1, str(exc))
        return DrawnRecording(index, healthy, scenario, drawn, attempt + 1)
    return DrawnRecording(index, healthy, None, {}, options.max_attempts,
                          f"no possible gear set in {options.max_attempts} draws (the last: "
                          f"{last}); widen the gear set's draws or raise [dataset] max_attempts")


def _possible_gearset(table: dict[str, Any]) -> GearSet:
    """The drawn gear set if it can be built: assemblable, planets clear of each other."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", GeometryWarning)
        gearset = validated(GearSet, table, "gearset")
    for w in caught:
        if issubclass(w.category, GeometryWarning) and "tip circles overlap" in str(w.message):
            raise InputError(str(w.message), "gearset")
    return gearset


def _draw_fault(spec: DatasetSpec, rng: np.random.Generator, drawn: dict[str, Any],
                gearset: GearSet) -> dict[str, Any]:
    weights = np.asarray(spec.fault_weights, dtype=float)
    kind = int(rng.choice(len(weights), p=weights / weights.sum()))
    drawn["fault.kind"] = kind
    table = {k: v for k, v in spec.fault_kinds[kind].items() if k not in FAULT_KIND_KEYS}
    fault = {name: _resolve(value, rng, drawn, f"fault.{name}") for name, value in table.items()}
    if fault.get("planet") == "any":
        fault["planet"] = drawn["fault.planet"] = int(rng.integers(1, gearset.n_planets + 1))
    return fault


def _resolve(value: Any, rng: np.random.Generator, drawn: dict[str, Any], key: str) -> Any:
    """``value`` with every draw in it replaced by a drawn value, recorded in ``drawn``."""
    if is_draw(value):
        if "choice" in value:
            items = value["choice"]
            k = int(rng.integers(len(items)))
            item = items[k]
            if isinstance(item, dict | list):
                drawn[f"{key}.choice"] = k
                return _resolve(item, rng, drawn, key)
            drawn[key] = item
            return item
        lo, hi = value["range"]
        if isinstance(lo, int) and isinstance(hi, int):
            number: int | float = int(rng.integers(lo, hi, endpoint=True))
        else:
            number = float(rng.uniform(lo, hi))
        drawn[key] = number
        return number
    if isinstance(value, dict):
        return {k: _resolve(v, rng, drawn, f"{key}.{k}") for k, v in value.items()}
    if isinstance(value, list):
        return [_resolve(v, rng, drawn, f"{key}[{i}]") for i, v in enumerate(value)]
    return value
