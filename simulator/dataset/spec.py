"""Dataset specifications: a scenario file whose values may be draws, plus a ``[dataset]`` table.

Contract, section "Datasets" (docs/contract.md): any value of the scenario tables (a number, a
string, a list or a whole table such as ``gearset``) may be replaced by ``{choice = [a, b, ...]}``
(uniform among the items) or ``{range = [lo, hi]}`` (uniform in ``[lo, hi]``; whole numbers, both
ends included, when both ends are integers). ``[dataset]`` gives ``count``, ``seed``, ``format``
and ``healthy_fraction``; each ``[[faults]]`` entry is a fault *kind*, one of which is drawn per
faulty recording with probability proportional to its ``weight`` (default 1), and its ``planet``
may be ``"any"`` (uniform among the drawn gear set's planets).

Extensions (docs/datasets.md): ``[dataset] max_attempts`` (redraws of an impossible gear set,
default 100); a ``[gearset]`` without ``ring_teeth`` gets the standard ``Z_r = Z_s + 2 Z_p``; a
``[sensor]`` without ``seed`` gets a noise seed drawn per recording.

Everything that can be checked without drawing is checked here, before any work starts, and each
bad value is named by its dotted key (``faults[1].member``, ``sensor.duration_s``): the draw syntax
(an empty choice, a range whose ends are reversed or not numbers), unknown tables and keys, every
fixed value and every choice and range end against the scenario's own field types (so an unknown
member or a negative run-out is refused), fault weights, and planets that can never fit around
the sun. What depends on a combination of draws (planets off the assembly grid, neighbouring
planets' tips overlapping) is not an error: such a draw is redrawn (:mod:`simulator.dataset.draw`).
"""

from __future__ import annotations

import json
import math
import os
import types
import typing
from functools import cached_property
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from diagnostics.errors import InputError
from diagnostics.kinematics import MAX_PLANETS, GearSet, OperatingPoint
from diagnostics.validation import validated
from simulator.scenario import (
    SECTIONS,
    Fault,
    ModelOptions,
    PhysicsSection,
    SensorOptions,
    in_file,
    read_tables,
)

_FROZEN = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)

#: The keys that make a table a draw.
DRAW_KEYS = ("choice", "range")
#: Most recordings one dataset may ask for (six-digit file names up to a million; wider beyond).
MAX_COUNT = 10_000_000
#: The model of each scenario table (``faults`` entries are :class:`~simulator.scenario.Fault`).
TABLE_MODELS: dict[str, type[BaseModel]] = {
    "gearset": GearSet, "operating": OperatingPoint, "model": ModelOptions,
    "physics": PhysicsSection, "faults": Fault, "sensor": SensorOptions,
}
#: Keys of a spec's fault kind that are not :class:`~simulator.scenario.Fault` fields.
FAULT_KIND_KEYS = ("weight",)


class DatasetOptions(BaseModel):
    """``[dataset]``: how many recordings, from which seed, in which format.

    Parameters
    ----------
    count : int
        Recordings in the dataset (indices ``0 .. count - 1``).
    seed : int
        Seed of every draw; with the spec and a recording's index it fixes the recording.
    format : {"mcap", "csv"}
        Recording format (CSV files get their JSON side file).
    healthy_fraction : float
        Share of recordings without faults: exactly ``round(count * healthy_fraction)`` of them.
    max_attempts : int
        Draws of one recording tried before it is reported failed, when its gear set cannot be
        assembled or its planets overlap (extension).
    """

    model_config = _FROZEN

    count: int = Field(ge=1, le=MAX_COUNT)
    seed: int = Field(default=0, ge=0, lt=2**63)
    format: Literal["mcap", "csv"] = "mcap"
    healthy_fraction: float = Field(default=0.0, ge=0.0, le=1.0)
    max_attempts: int = Field(default=100, ge=1, le=100_000)

    @property
    def n_healthy(self) -> int:
        """Recordings without faults, ``round(count * healthy_fraction)``."""
        return round(self.count * self.healthy_fraction)


class DatasetSpec(BaseModel):
    """A validated dataset specification (immutable).

    Build it with :func:`dataset_spec_from_dict` or :func:`load_dataset_spec`, which check every
    value first; the constructor alone does not.

    Parameters
    ----------
    dataset : DatasetOptions
    template_json : str
        The scenario tables with their draws, as JSON (key order kept: it is the draw order).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    dataset: DatasetOptions
    template_json: str

    @cached_property
    def template(self) -> dict[str, Any]:
        """The scenario tables with their draws (a fresh copy on each access is not needed: the
        draw code never mutates it)."""
        return json.loads(self.template_json)

    @property
    def fault_kinds(self) -> list[dict[str, Any]]:
        """The ``[[faults]]`` entries: one is drawn per faulty recording."""
        return list(self.template.get("faults", []))

    @property
    def fault_weights(self) -> list[float]:
        """Each fault kind's weight (default 1)."""
        return [float(k.get("weight", 1.0)) for k in self.fault_kinds]

    def to_json_dict(self) -> dict[str, Any]:
        """The spec as its file's tables (what ``dataset.json`` stores)."""
        return {"dataset": self.dataset.model_dump(mode="json"), **self.template}


def is_draw(value: Any) -> bool:
    """Whether a value is a draw, ``{choice = [...]}`` or ``{range = [lo, hi]}``."""
    return isinstance(value, dict) and any(k in value for k in DRAW_KEYS)


def load_dataset_spec(path: str | os.PathLike[str]) -> DatasetSpec:
    """Read and validate a dataset SPEC file (TOML, or JSON when it ends in ``.json``).

    Raises
    ------
    InputError
        An unreadable file, or the first bad value, named ``FILE: dotted.key``.
    """
    where = os.fspath(path)
    return dataset_spec_from_dict(read_tables(path), where)


def dataset_spec_from_dict(data: dict[str, Any], source: str | None = None) -> DatasetSpec:
    """Validate a dataset spec given as its tables (parsed TOML or JSON).

    Parameters
    ----------
    data : dict
        ``[dataset]`` and the scenario tables, any value of which may be a draw.
    source : str, optional
        File name put in front of error messages.

    Raises
    ------
    InputError
        The first bad value, its dotted key named (see the module's docstring).
    """
    try:
        return _validated_spec(data)
    except InputError as exc:
        raise (in_file(exc, source) if source else exc) from None


def _validated_spec(data: Any) -> DatasetSpec:
    if not isinstance(data, dict):
        raise InputError("a dataset spec is a table of tables ([dataset], [gearset], ...)")
    tables = ("dataset", *SECTIONS)
    unknown = [k for k in data if k not in tables]
    if unknown:
        raise InputError(f"unknown table {unknown[0]!r}; the tables are {', '.join(tables)}")
    for required in ("dataset", "gearset", "operating"):
        if required not in data:
            raise InputError(f"required table [{required}] is missing")
    options = validated(DatasetOptions, data["dataset"], "dataset")
    template = {k: v for k, v in data.items() if k != "dataset"}
    for table, value in template.items():
        if table == "faults":
            _check_fault_kinds(value, options)
        else:
            _check_node(value, table, TABLE_MODELS[table], table)
    _check_planets_fit(template["gearset"])
    return DatasetSpec(dataset=options, template_json=json.dumps(template))


# ------------------------------------------------------------------------------------------------
# draw syntax and field types
# ------------------------------------------------------------------------------------------------
def _check_draw(value: dict[str, Any], key: str) -> list[Any]:
    """The candidates of a draw (the choice's items, or a range's two ends), its syntax checked."""
    kinds = [k for k in DRAW_KEYS if k in value]
    if len(kinds) != 1 or len(value) != 1:
        raise InputError(f"a draw is {{choice = [...]}} or {{range = [lo, hi]}} alone, got keys "
                         f"{sorted(value)}", key)
    items = value[kinds[0]]
    if kinds[0] == "choice":
        if not isinstance(items, list) or not items:
            raise InputError(f"choice = {items!r}: give a non-empty list of values", key)
        return items
    numbers = isinstance(items, list) and len(items) == 2 and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in items)
    if not numbers or not all(math.isfinite(v) for v in items):
        raise InputError(f"range = {items!r}: give two finite numbers [lo, hi]", key)
    lo, hi = items
    if lo > hi:
        raise InputError(f"range = [{lo!r}, {hi!r}] is empty: give lo <= hi", key)
    return items


def _check_node(value: Any, key: str, model: type[BaseModel] | None, leaf: Any) -> None:
    """Check a value (draws resolved into their candidates) against the table model it sits in.

    ``model`` is the pydantic model of a table value, or ``None`` for a leaf, whose adapter is
    ``leaf`` (a :class:`~pydantic.TypeAdapter`, or ``None`` when it is not checked alone).
    """
    if is_draw(value):
        for k, candidate in enumerate(_check_draw(value, key)):
            where = f"{key}.choice[{k}]" if "choice" in value else key
            _check_node(candidate, where if model is not None else key, model, leaf)
        return
    if model is not None:
        if not isinstance(value, dict):
            raise InputError(f"{value!r}: give a table of keys", key)
        for name, item in value.items():
            sub_model, sub_leaf = _field(model, name, f"{key}.{name}")
            _check_node(item, f"{key}.{name}", sub_model, sub_leaf)
        return
    if isinstance(value, list):
        if any(is_draw(v) for v in value):
            for i, item in enumerate(value):
                if is_draw(item):
                    _check_draw(item, f"{key}[{i}]")
            return  # checked whole once drawn
    if isinstance(leaf, TypeAdapter):
        try:
            leaf.validate_python(value)
        except ValidationError as exc:
            err = exc.errors()[0]
            msg = err.get("msg", "invalid value").removeprefix("Value error, ")
            raise InputError(f"{msg} (given {value!r})", key) from None
    elif callable(leaf):
        leaf(value, key)


def _field(model: type[BaseModel], name: str, key: str) -> tuple[type[BaseModel] | None, Any]:
    """The sub-model (for a table) or the leaf check of key ``name`` of ``model``."""
    if model is GearSet and name == "n_planets":
        return None, _check_n_planets
    info = model.model_fields.get(name)
    if info is None:
        extra = {GearSet: ", n_planets", Fault: ", weight"}.get(model, "")
        allowed = ", ".join(model.model_fields) + extra
        raise InputError(f"unknown key; the keys here are {allowed}", key)
    sub = _model_in(info.annotation)
    if sub is not None:
        return sub, None
    try:
        adapter = TypeAdapter(Annotated[info.annotation, info],
                              config=ConfigDict(strict=True, allow_inf_nan=False))
    except Exception:  # noqa: BLE001 - a type pydantic cannot check alone: checked once drawn
        adapter = None
    return None, adapter


def _model_in(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model a field holds (``MemberPhysics | None`` -> ``MemberPhysics``)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        for arg in typing.get_args(annotation):
            if isinstance(arg, type) and issubclass(arg, BaseModel):
                return arg
    return None


def _check_n_planets(value: Any, key: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_PLANETS:
        raise InputError(f"n_planets = {value!r}: give a whole number of planets from 1 to "
                         f"{MAX_PLANETS}", key)


def _check_planet(value: Any, key: str) -> None:
    if value == "any":
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(f"planet = {value!r}: give a 1-based planet number or \"any\"", key)


def _check_weight(value: Any, key: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value >= 0):
        raise InputError(f"weight = {value!r}: give a number >= 0 (relative frequency of this "
                         "fault kind)", key)


def _check_fault_kinds(kinds: Any, options: DatasetOptions) -> None:
    if not isinstance(kinds, list) or not all(isinstance(k, dict) for k in kinds):
        raise InputError("give fault kinds as [[faults]] tables", "faults")
    for i, kind in enumerate(kinds):
        key = f"faults[{i}]"
        if is_draw(kind):
            raise InputError("a fault kind is a table, not a draw: give several [[faults]] "
                             "kinds with weights instead", key)
        if "member" not in kind:
            raise InputError("required key is missing", f"{key}.member")
        for name, item in kind.items():
            if name == "weight":
                _check_weight(item, f"{key}.weight")
                continue
            if name == "planet":
                if is_draw(item):
                    for candidate in _check_draw(item, f"{key}.planet"):
                        _check_planet(candidate, f"{key}.planet")
                else:
                    _check_planet(item, f"{key}.planet")
                continue
            sub_model, sub_leaf = _field(Fault, name, f"{key}.{name}")
            _check_node(item, f"{key}.{name}", sub_model, sub_leaf)
    faulty = options.count - options.n_healthy
    if faulty and not kinds:
        raise InputError(f"{faulty} of the {options.count} recordings are faulty but no fault "
                         "kind is given: add [[faults]] entries, or set [dataset] "
                         "healthy_fraction = 1", "faults")
    if faulty and kinds and sum(float(k.get("weight", 1.0)) for k in kinds) <= 0.0:
        raise InputError("every fault kind has weight 0: give at least one a positive weight",
                         "faults")


# ------------------------------------------------------------------------------------------------
# planets that never fit
# ------------------------------------------------------------------------------------------------
def _candidates(value: Any) -> list[Any] | None:
    """Every value a fixed value or a draw can give, as far as it matters here: a choice's items,
    a range's two ends (the tip check is monotonic in each), or ``None`` if not a plain number."""
    if is_draw(value):
        items = value.get("choice", value.get("range"))
        return items if all(isinstance(v, int | float) and not isinstance(v, bool)
                            for v in items) else None
    return [value] if isinstance(value, int | float) and not isinstance(value, bool) else None


def _check_planets_fit(gearset: Any) -> None:
    """Refuse equally spaced planets that can never fit around the sun, whatever is drawn.

    ``N`` standard planets of ``Z_p`` teeth on the centre circle of diameter ``Z_s + Z_p`` modules
    clear each other when the chord between neighbouring centres, ``(Z_s + Z_p) sin(pi / N)``,
    exceeds the planets' tip diameter ``Z_p + 2`` modules. The margin grows with ``Z_s`` and
    shrinks with ``Z_p`` and ``N``, so the most favourable draw is the largest sun, the smallest
    planet and the fewest planets; if even that overlaps, no draw fits.
    """
    if is_draw(gearset):
        for k, candidate in enumerate(gearset["choice"] if "choice" in gearset else []):
            if isinstance(candidate, dict):
                try:
                    _check_planets_fit(candidate)
                except InputError as exc:
                    raise InputError(exc.reason, f"gearset.choice[{k}].n_planets") from None
        return
    if not isinstance(gearset, dict) or "n_planets" not in gearset:
        return
    suns, planets, counts = (_candidates(gearset.get(k)) for k in
                             ("sun_teeth", "planet_teeth", "n_planets"))
    if not (suns and planets and counts):
        return
    z_s, z_p, n = max(suns), min(planets), min(counts)
    if n < 2:
        return
    chord = (z_s + z_p) * math.sin(math.pi / n)
    if chord <= z_p + 2:
        raise InputError(
            f"{n} planets never fit: even with the largest sun ({z_s} teeth) and the smallest "
            f"planet ({z_p} teeth) neighbouring centres are {chord:.1f} modules apart, within the "
            f"planets' tip diameter of {z_p + 2} modules; give fewer planets, a larger sun or "
            "smaller planets", "gearset.n_planets")
