"""Features and labels of a dataset directory, and a train/evaluation split by gear set.

A dataset is a directory of recordings with a ``manifest.csv`` (contract: "Datasets", the output
of ``sidebands dataset``): one row per recording with at least ``index``, ``file``, ``status``,
``fault_member`` and the gear set's ``sun_teeth``, ``planet_teeth``, ``ring_teeth`` and
``n_planets``. Each recording carries its scenario, so its gear context comes from the file
(:func:`~diagnostics.diagnosis.gear_context`).

A learned model is only worth something on gear sets it has not seen: the sideband orders, and
with them which lines a family occupies, are set by the tooth counts and ``N``, so records of
one gear set are not independent of each other. :func:`split_by_gear_set` therefore splits
*gear sets*, not records, and every split is checked (:func:`check_disjoint`); a model also
refuses an evaluation on the gear sets it was trained on
(:meth:`~diagnostics.learned.model.LearnedAttributor.check_unseen`).
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from diagnostics.diagnosis import diagnose, gear_context
from diagnostics.errors import InputError
from diagnostics.learned.features import FEATURE_NAMES, diagnosis_features
from diagnostics.learned.model import CLASSES, GearSetKey, project_version
from diagnostics.recordings.file_io import read_recording
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings

#: Manifest columns this module reads (the contract's manifest has these and more).
MANIFEST_COLUMNS = ("index", "file", "status", "fault_member", "sun_teeth", "planet_teeth",
                    "ring_teeth", "n_planets")
#: The gear set's columns, in the order of a :data:`~diagnostics.learned.model.GearSetKey`.
GEAR_SET_COLUMNS = ("sun_teeth", "planet_teeth", "ring_teeth", "n_planets")


def read_manifest(directory: str | os.PathLike[str]) -> list[dict[str, str]]:
    """The rows of a dataset's ``manifest.csv`` (every column, as text).

    Raises
    ------
    InputError
        No manifest, or one without the columns of :data:`MANIFEST_COLUMNS` (named).
    """
    path = Path(directory) / "manifest.csv"
    if not path.is_file():
        raise InputError("no manifest.csv: give a directory written by `sidebands dataset`",
                         str(directory))
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in MANIFEST_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise InputError(f"the manifest lacks the columns {missing}: a dataset manifest has "
                             f"{list(MANIFEST_COLUMNS)} at least", str(path))
        return list(reader)


def gear_set_of(row: dict[str, Any], where: str | None = None) -> GearSetKey:
    """A manifest row's gear set ``(sun_teeth, planet_teeth, ring_teeth, n_planets)``."""
    try:
        a, b, c, d = (int(float(row[k])) for k in GEAR_SET_COLUMNS)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"the gear set columns {list(GEAR_SET_COLUMNS)} must be whole numbers, "
                         f"not {[row.get(k) for k in GEAR_SET_COLUMNS]}", where) from exc
    return (a, b, c, d)


def split_by_gear_set(gear_sets: Sequence[GearSetKey], eval_fraction: float = 0.3,
                      seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Indices of a training and an evaluation part that share no gear set.

    Whole gear sets are drawn for evaluation (scikit-learn's
    :class:`~sklearn.model_selection.GroupShuffleSplit`, ``test_size`` a share of the gear sets),
    so no record of an evaluation gear set is trained on.

    Parameters
    ----------
    gear_sets : sequence of GearSetKey
        Each record's gear set.
    eval_fraction : float
        Share of the distinct gear sets held out, in (0, 1).
    seed : int

    Returns
    -------
    train, evaluate : ndarray of int
        Record indices, sorted.

    Raises
    ------
    InputError
        Fewer than two distinct gear sets, or a fraction outside (0, 1).
    """
    from sklearn.model_selection import GroupShuffleSplit

    keys = [tuple(int(v) for v in g) for g in gear_sets]
    distinct = sorted(set(keys))
    if len(distinct) < 2:
        raise InputError(f"{len(distinct)} distinct gear set(s): a split by gear set needs at "
                         "least two", "gear_sets")
    if not 0.0 < eval_fraction < 1.0:
        raise InputError(f"eval_fraction = {eval_fraction}: give a share in (0, 1)",
                         "eval_fraction")
    groups = np.array([distinct.index(k) for k in keys])
    n_eval = min(max(1, round(eval_fraction * len(distinct))), len(distinct) - 1)
    splitter = GroupShuffleSplit(n_splits=1, test_size=n_eval, random_state=seed)
    train, evaluate = next(splitter.split(np.zeros(len(keys)), groups=groups))
    train, evaluate = np.sort(train), np.sort(evaluate)
    check_disjoint([keys[i] for i in train], [keys[i] for i in evaluate])
    return train, evaluate


def check_disjoint(train: Sequence[GearSetKey], evaluate: Sequence[GearSetKey],
                   where: str | None = None) -> None:
    """Refuse an evaluation that shares a gear set with the training.

    Raises
    ------
    InputError
        Naming the shared gear sets.
    """
    shared = sorted({tuple(g) for g in train} & {tuple(g) for g in evaluate})
    if shared:
        raise InputError(f"the evaluation shares {len(shared)} gear set(s) with the training "
                         f"(sun, planet, ring teeth, planets): {shared}; split by gear set",
                         where)


# --------------------------------------------------------------------------------------------
# features of a directory
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RecordResult:
    """One recording's features and the rule-based verdict on it.

    ``features`` is None when the diagnosis refused the record (``error`` says why); ``rule``
    is the top attribution's member, ``"healthy"`` without one, or ``"refused"``.
    """

    file: str
    label: str
    gear_set: GearSetKey
    features: tuple[float, ...] | None
    rule: str
    error: str | None = None


@dataclass(frozen=True)
class DatasetFeatures:
    """The usable records of a dataset (the refused ones in ``refused``)."""

    features: np.ndarray
    labels: tuple[str, ...]
    gear_sets: tuple[GearSetKey, ...]
    rule: tuple[str, ...]
    files: tuple[str, ...]
    refused: tuple[RecordResult, ...]

    @classmethod
    def of(cls, results: Sequence[RecordResult]) -> DatasetFeatures:
        ok = [r for r in results if r.features is not None]
        x = np.array([r.features for r in ok], dtype=float).reshape(len(ok), len(FEATURE_NAMES))
        return cls(x, tuple(r.label for r in ok), tuple(r.gear_set for r in ok),
                   tuple(r.rule for r in ok), tuple(r.file for r in ok),
                   tuple(r for r in results if r.features is None))


def record_features(path: str | os.PathLike[str], label: str, gear_set: GearSetKey,
                    settings: DiagnosisSettings = DEFAULT_SETTINGS,
                    cache_dir: str | os.PathLike[str] | None = None) -> RecordResult:
    """Diagnose one recording and return its features and the rule-based verdict.

    A record the diagnosis refuses (an :class:`~diagnostics.errors.InputError`: too short, too
    coarsely sampled) is a result with ``features=None``. With ``cache_dir`` the result is kept
    in a JSON file keyed by the file's path, size and modification time, the feature list, the
    settings and the project version, so a second pass over the same files reads it back.
    """
    path = Path(path)
    cache = _cache_path(path, settings, cache_dir) if cache_dir is not None else None
    if cache is not None and cache.is_file():
        data = json.loads(cache.read_text())
        return RecordResult(str(path), label, gear_set,
                            None if data["features"] is None else tuple(data["features"]),
                            data["rule"], data["error"])
    try:
        recording = read_recording(path)
        context = gear_context(recording)
        diagnosis = diagnose(recording, context, settings=settings)
        values = tuple(float(v) for v in diagnosis_features(diagnosis, context, settings))
        top = diagnosis.report.attributions
        result = RecordResult(str(path), label, gear_set, values,
                              top[0].source if top else "healthy")
    except InputError as exc:
        result = RecordResult(str(path), label, gear_set, None, "refused", str(exc))
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"features": result.features, "rule": result.rule,
                                   "error": result.error}))
        tmp.replace(cache)
    return result


def _cache_path(path: Path, settings: DiagnosisSettings, cache_dir: str | os.PathLike[str]) -> Path:
    st = path.stat()
    key = json.dumps([str(path.resolve()), st.st_size, st.st_mtime_ns, FEATURE_NAMES,
                      settings.model_dump_json(), project_version()])
    return Path(cache_dir) / f"{hashlib.sha1(key.encode()).hexdigest()[:24]}.json"


def dataset_records(directory: str | os.PathLike[str]) -> list[tuple[Path, str, GearSetKey]]:
    """``(file, label, gear set)`` of every recording of a dataset whose status is ``ok``.

    Raises
    ------
    InputError
        A manifest row with a label outside :data:`~diagnostics.learned.model.CLASSES`, or
        without a whole-number gear set (named by its row).
    """
    directory = Path(directory)
    out = []
    for row in read_manifest(directory):
        if row["status"] != "ok":
            continue
        where = f"{directory / 'manifest.csv'}: row index {row['index']}"
        label = row["fault_member"]
        if label not in CLASSES:
            raise InputError(f"fault_member = {label!r}: a label is one of {list(CLASSES)}", where)
        out.append((directory / row["file"], label, gear_set_of(row, where)))
    return out


def dataset_features(directory: str | os.PathLike[str], *,
                     settings: DiagnosisSettings = DEFAULT_SETTINGS,
                     cache_dir: str | os.PathLike[str] | None = None,
                     progress: Callable[[int, int], None] | None = None) -> DatasetFeatures:
    """Features, labels, gear sets and rule-based verdicts of a dataset's recordings.

    Parameters
    ----------
    directory : path-like
        A dataset directory (``manifest.csv`` and the recordings it lists).
    settings : DiagnosisSettings
    cache_dir : path-like, optional
        Where to keep each record's result (:func:`record_features`).
    progress : callable, optional
        Called with ``(done, total)`` after each record.
    """
    records = dataset_records(directory)
    results = []
    for i, (path, label, gear_set) in enumerate(records):
        results.append(record_features(path, label, gear_set, settings, cache_dir))
        if progress is not None:
            progress(i + 1, len(records))
    return DatasetFeatures.of(results)
