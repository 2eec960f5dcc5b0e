"""The learned model: it predicts, it survives a save and a load, and it refuses a mismatch."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from diagnostics.errors import InputError
from diagnostics.learned.features import FEATURE_NAMES
from diagnostics.learned.model import CLASSES, LearnedAttributor, project_version

SETS = [(80, 30, 140, 4), (25, 32, 89, 3), (61, 24, 109, 5)]


def separable(n_per_class: int = 12, seed: int = 0):
    """Feature rows whose class shows in one feature each (a member's family SNR), plus noise:
    a stand-in for diagnoses, enough to fit and compare models without simulating."""
    rng = np.random.default_rng(seed)
    column = {c: FEATURE_NAMES.index(f"{c}_family_snr_db") for c in ("sun", "ring", "planet")}
    rows, labels = [], []
    for cls in CLASSES:
        for _ in range(n_per_class):
            x = rng.normal(0.0, 1.0, len(FEATURE_NAMES))
            if cls != "healthy":
                x[column[cls]] += 30.0
            rows.append(x)
            labels.append(cls)
    gear_sets = [SETS[i % len(SETS)] for i in range(len(labels))]
    return np.array(rows), labels, gear_sets


@pytest.fixture(scope="module")
def model() -> LearnedAttributor:
    x, y, g = separable()
    return LearnedAttributor.train(x, y, g, max_iter=30)


def test_model_learns_a_separable_problem(model: LearnedAttributor) -> None:
    """Classes that one feature separates by 30 standard deviations are all told apart."""
    x, y, _ = separable(seed=1)
    assert model.predict(x) == y
    p = model.predict_proba(x)
    assert p.shape == (len(y), len(CLASSES))
    np.testing.assert_allclose(p.sum(axis=1), 1.0)


def test_saved_and_loaded_model_predicts_the_same(model: LearnedAttributor, tmp_path: Path) -> None:
    path = tmp_path / "model.zip"
    model.save(path)
    loaded = LearnedAttributor.load(path)
    x, _, _ = separable(seed=2)
    np.testing.assert_array_equal(loaded.predict_proba(x), model.predict_proba(x))
    assert loaded.feature_names == FEATURE_NAMES
    assert loaded.trained_gear_sets == tuple(sorted(SETS))
    assert loaded.project_version == project_version()


def test_model_of_another_feature_list_is_refused(model: LearnedAttributor,
                                                  tmp_path: Path) -> None:
    """A feature renamed (or reordered) since the model was fitted: its columns would be read
    as other figures, so the load refuses, naming the file and the first differing feature."""
    path = tmp_path / "model.zip"
    model.save(path)
    changed = list(FEATURE_NAMES)
    changed[3] = "sun_something_else"
    with pytest.raises(InputError) as err:
        LearnedAttributor.load(path, feature_names=changed)
    assert str(path) in str(err.value)
    assert "feature 3" in str(err.value) and "sun_something_else" in str(err.value)
    n = len(FEATURE_NAMES)
    with pytest.raises(InputError, match=f"has {n} features and this code {n - 1}"):
        LearnedAttributor.load(path, feature_names=FEATURE_NAMES[:-1])


def test_model_of_another_project_version_is_refused(model: LearnedAttributor,
                                                     tmp_path: Path) -> None:
    path = tmp_path / "model.zip"
    model.save(path)
    with pytest.raises(InputError) as err:
        LearnedAttributor.load(path, version="99.0.0")
    message = str(err.value)
    assert str(path) in message and "99.0.0" in message and repr(project_version()) in message


def test_model_of_another_scikit_learn_is_refused_before_unpickling(model: LearnedAttributor,
                                                                   tmp_path: Path) -> None:
    """The check reads model.json first: a file whose estimator is not even a pickle is still
    refused for its version, so nothing of a mismatched file is unpickled."""
    path = tmp_path / "model.zip"
    meta = model.metadata() | {"sklearn_version": "0.1"}
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("model.json", json.dumps(meta))
        z.writestr("estimator.joblib", b"not a pickle")
    with pytest.raises(InputError, match=r"scikit-learn '0\.1'") as err:
        LearnedAttributor.load(path)
    assert str(path) in str(err.value)


def test_file_that_is_not_a_model_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "model.zip"
    path.write_bytes(b"PK but not really")
    with pytest.raises(InputError, match="not a saved sidebands model") as err:
        LearnedAttributor.load(path)
    assert str(path) in str(err.value)


def test_evaluation_on_a_training_gear_set_is_refused(model: LearnedAttributor) -> None:
    """Records of one gear set share their sideband orders: scoring on a trained-on set would
    measure memory, not transfer."""
    model.check_unseen([(41, 19, 79, 4)])
    with pytest.raises(InputError, match=r"\(25, 32, 89, 3\)"):
        model.check_unseen([(41, 19, 79, 4), (25, 32, 89, 3)], "eval-dir")


def test_features_of_the_wrong_width_are_refused(model: LearnedAttributor) -> None:
    with pytest.raises(InputError, match=f"{len(FEATURE_NAMES)} features"):
        model.predict(np.zeros((2, len(FEATURE_NAMES) - 1)))


def test_unknown_label_is_refused() -> None:
    x, y, g = separable(n_per_class=3)
    y[0] = "carrier"
    with pytest.raises(InputError, match="carrier"):
        LearnedAttributor.train(x, y, g)
