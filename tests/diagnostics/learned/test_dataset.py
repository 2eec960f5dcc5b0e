"""A dataset directory's features and labels, and the train/evaluation split by gear set."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from diagnostics.errors import InputError
from diagnostics.learned.dataset import (
    check_disjoint,
    dataset_features,
    read_manifest,
    split_by_gear_set,
)
from diagnostics.learned.features import FEATURE_NAMES
from diagnostics.learned.model import LearnedAttributor
from diagnostics.recordings.file_io import write_recording
from tests.diagnostics.learned.conftest import GEARSETS, record

#: Eight gear sets, each repeated: records of one set share their sideband orders.
REPEATED_SETS = [(80, 30, 140, 4), (25, 32, 89, 3), (61, 24, 109, 5), (64, 17, 98, 6),
                 (46, 26, 98, 4), (52, 22, 96, 4), (73, 26, 125, 4), (41, 19, 79, 4)]
MANIFEST_HEADER = ["index", "file", "status", "error", "fault_member", "fault_planet",
                   "runout_um", "sun_teeth", "planet_teeth", "ring_teeth", "n_planets"]


def repeated_gear_sets(seed: int) -> list[tuple[int, int, int, int]]:
    """Forty records of the eight sets above, 3-7 records per set, shuffled."""
    rng = np.random.default_rng(seed)
    sets = [s for s in REPEATED_SETS for _ in range(int(rng.integers(3, 8)))]
    rng.shuffle(sets)
    return sets


@pytest.mark.parametrize("seed", range(6))
def test_split_never_puts_an_evaluation_gear_set_in_the_training(seed: int) -> None:
    """Whole gear sets go to one side: no gear set of the evaluation part appears in the
    training part, and every record is on exactly one side."""
    sets = repeated_gear_sets(seed)
    train, evaluate = split_by_gear_set(sets, eval_fraction=0.3, seed=seed)
    assert len(evaluate) > 0 and len(train) > 0
    assert {sets[i] for i in train}.isdisjoint({sets[i] for i in evaluate})
    assert sorted([*train, *evaluate]) == list(range(len(sets)))
    assert len({sets[i] for i in evaluate}) == round(0.3 * len(REPEATED_SETS))


def test_model_trained_on_one_part_refuses_the_records_of_its_own_gear_sets() -> None:
    """The split's training part fits a model that accepts the evaluation part and refuses
    any record of a gear set it was trained on."""
    sets = repeated_gear_sets(0)
    train, evaluate = split_by_gear_set(sets, seed=0)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(len(sets), len(FEATURE_NAMES)))
    labels = ["healthy" if i % 2 else "planet" for i in range(len(sets))]
    model = LearnedAttributor.train(x[train], [labels[i] for i in train],
                                    [sets[i] for i in train], max_iter=5)
    assert set(model.trained_gear_sets).isdisjoint({sets[i] for i in evaluate})
    model.check_unseen([sets[i] for i in evaluate])
    with pytest.raises(InputError, match="were in the training set"):
        model.check_unseen([sets[i] for i in evaluate] + [sets[train[0]]])


def test_shared_gear_set_is_refused_by_name() -> None:
    with pytest.raises(InputError, match=r"\(80, 30, 140, 4\)"):
        check_disjoint([(80, 30, 140, 4), (25, 32, 89, 3)], [(80, 30, 140, 4)])


def test_split_of_a_single_gear_set_is_refused() -> None:
    with pytest.raises(InputError, match="at least two"):
        split_by_gear_set([(80, 30, 140, 4)] * 5)


def write_dataset(directory: Path, cases: list[tuple[str, str | None, int | None]]) -> None:
    """A dataset directory in the contract's layout (recordings and manifest.csv)."""
    directory.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, (gearset, member, planet) in enumerate(cases):
        name = f"{i:06d}.mcap"
        write_recording(record(gearset, member, planet), directory / name)
        gs = GEARSETS[gearset]
        rows.append([i, name, "ok", "", member or "healthy", planet or "", 20.0 if member else 0.0,
                     gs["sun_teeth"], gs["planet_teeth"], gs["ring_teeth"], gs["n_planets"]])
    rows.append([len(cases), f"{len(cases):06d}.mcap", "failed", "a draw that failed", "sun", "",
                 5.0, 80, 30, 140, 4])
    with (directory / "manifest.csv").open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(MANIFEST_HEADER)
        writer.writerows(rows)


def test_dataset_directory_gives_features_labels_and_the_rule_verdicts(tmp_path: Path) -> None:
    """Every recording the manifest lists as ok is diagnosed from its own scenario; the failed
    row is skipped; the rule-based verdict is the top attribution (healthy without one); a
    second pass reads the cache and gives the same numbers."""
    directory = tmp_path / "dataset"
    write_dataset(directory, [("paper", None, None), ("paper", "planet", 2)])
    cache = tmp_path / "cache"
    first = dataset_features(directory, cache_dir=cache)
    assert first.features.shape == (2, len(FEATURE_NAMES))
    assert first.labels == ("healthy", "planet")
    assert first.rule == ("healthy", "planet")
    assert first.gear_sets == ((80, 30, 140, 4),) * 2
    assert first.refused == ()
    assert len(list(cache.glob("*.json"))) == 2
    again = dataset_features(directory, cache_dir=cache)
    np.testing.assert_array_equal(again.features, first.features)


def test_manifest_without_a_contract_column_is_refused(tmp_path: Path) -> None:
    (tmp_path / "manifest.csv").write_text("index,file,status\n0,000000.mcap,ok\n")
    with pytest.raises(InputError, match="fault_member") as err:
        read_manifest(tmp_path)
    assert "manifest.csv" in str(err.value)


def test_directory_without_a_manifest_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no manifest.csv"):
        read_manifest(tmp_path)


def test_record_the_diagnosis_refuses_is_kept_apart_with_its_reason(tmp_path: Path) -> None:
    """A record of 5 carrier revolutions cannot separate the families (the resolution check
    asks for about 20 on this set): it gets no features, the rule verdict ``refused`` and the
    diagnosis's message, which names the file."""
    directory = tmp_path / "dataset"
    directory.mkdir()
    write_recording(record("paper", duration_s=0.5), directory / "000000.mcap")
    with (directory / "manifest.csv").open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(MANIFEST_HEADER)
        writer.writerow([0, "000000.mcap", "ok", "", "healthy", "", 0.0, 80, 30, 140, 4])
    data = dataset_features(directory)
    assert data.features.shape == (0, len(FEATURE_NAMES))
    (refused,) = data.refused
    assert refused.rule == "refused" and refused.features is None
    assert "000000.mcap" in refused.error and "revolutions" in refused.error
