"""A gradient-boosting classifier of the diagnosis features, saved with what it was trained on.

The model predicts the faulty member (``healthy``, ``sun``, ``ring`` or ``planet``) from
:data:`~diagnostics.learned.features.FEATURE_NAMES`, with scikit-learn's
:class:`~sklearn.ensemble.HistGradientBoostingClassifier` (Friedman 2001; the histogram form of
Ke et al. 2017), class weights balanced so that a rare class is not sacrificed to a common one.

A saved model is a zip file: ``model.json`` (the feature list, the classes, the project's and
scikit-learn's versions, the gear sets trained on) and ``estimator.joblib`` (the fitted
estimator). :meth:`LearnedAttributor.load` reads and checks ``model.json`` *before* it
unpickles anything: a model of another feature list or another version is refused, naming the
file and the difference (a pickle is only trusted from the same code; load only files you made).

References
----------
.. [1] J.H. Friedman, "Greedy function approximation: a gradient boosting machine", Ann. Statist.
   29 (2001) 1189-1232.
.. [2] G. Ke et al., "LightGBM: a highly efficient gradient boosting decision tree", NeurIPS 30
   (2017).
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from diagnostics.errors import InputError
from diagnostics.learned.features import FEATURE_NAMES
from diagnostics.recordings.atomic import atomic_files

#: The labels, in the order of :meth:`LearnedAttributor.predict_proba`'s columns.
CLASSES = ("healthy", "sun", "ring", "planet")
#: What ``model.json`` says it is.
MODEL_FORMAT = "sidebands-learned-attributor"
MODEL_FORMAT_VERSION = 1
#: A gear set: ``(sun_teeth, planet_teeth, ring_teeth, n_planets)`` (the manifest's columns).
GearSetKey = tuple[int, int, int, int]


def project_version() -> str:
    """The installed ``sidebands`` version (``"dev"`` when running from a checkout)."""
    try:
        from importlib.metadata import version

        return version("sidebands")
    except Exception:  # noqa: BLE001 - not installed
        return "dev"


def _sklearn():
    try:
        import sklearn
        from sklearn.ensemble import HistGradientBoostingClassifier
    except ImportError as exc:  # pragma: no cover - the extra is missing
        raise InputError("the learned baseline needs scikit-learn: install "
                         "'sidebands[dataset]'", supply="scikit-learn") from exc
    return sklearn, HistGradientBoostingClassifier


@dataclass(frozen=True)
class LearnedAttributor:
    """A fitted classifier and what it was fitted on.

    Attributes
    ----------
    estimator : sklearn estimator
        Fitted, with ``classes_`` a subset of :data:`CLASSES`.
    feature_names : tuple of str
        The features it reads, in order.
    classes : tuple of str
        The columns of :meth:`predict_proba` (:data:`CLASSES`).
    trained_gear_sets : tuple of GearSetKey
        The gear sets of its training records, sorted: evaluation on any of them is refused
        (:meth:`check_unseen`).
    training_records : int
    project_version, sklearn_version : str
        The versions it was fitted with.
    """

    estimator: Any
    feature_names: tuple[str, ...]
    classes: tuple[str, ...]
    trained_gear_sets: tuple[GearSetKey, ...]
    training_records: int
    project_version: str
    sklearn_version: str
    settings: dict[str, Any] = field(default_factory=dict)

    # ----------------------------------------------------------------------------------------
    @classmethod
    def train(cls, features: np.ndarray, labels: Sequence[str], gear_sets: Sequence[GearSetKey],
              *, seed: int = 0, max_iter: int = 300, learning_rate: float = 0.08,
              max_leaf_nodes: int = 15, min_samples_leaf: int = 5,
              l2_regularization: float = 1.0) -> LearnedAttributor:
        """Fit the classifier on labelled feature vectors.

        Parameters
        ----------
        features : ndarray, shape (n, len(FEATURE_NAMES))
        labels : sequence of str
            One of :data:`CLASSES` per row.
        gear_sets : sequence of GearSetKey
            Each row's gear set (kept, to refuse evaluating on them).
        seed : int
            The estimator's ``random_state``.
        max_iter, learning_rate, max_leaf_nodes, min_samples_leaf, l2_regularization
            Boosting rounds, shrinkage, leaves per tree, records per leaf (scikit-learn's
            default of 20 would leave a dataset of a few hundred records nearly unsplit) and the
            leaves' L2 penalty.

        Raises
        ------
        InputError
            Wrong shape, unknown labels, or fewer than two classes.
        """
        sklearn, HGB = _sklearn()
        x = _checked_matrix(features, FEATURE_NAMES, "features")
        y = np.asarray(list(labels), dtype=object)
        if y.shape[0] != x.shape[0] or len(gear_sets) != x.shape[0]:
            raise InputError(f"{x.shape[0]} feature rows, {y.shape[0]} labels and "
                             f"{len(gear_sets)} gear sets: give one of each per record", "labels")
        unknown = sorted(set(y) - set(CLASSES))
        if unknown:
            raise InputError(f"unknown labels {unknown}: use {list(CLASSES)}", "labels")
        if len(set(y)) < 2:
            raise InputError(f"only the class {sorted(set(y))} is present: a classifier needs "
                             "at least two", "labels")
        estimator = HGB(max_iter=max_iter, learning_rate=learning_rate,
                        max_leaf_nodes=max_leaf_nodes, min_samples_leaf=min_samples_leaf,
                        l2_regularization=l2_regularization,
                        class_weight="balanced", early_stopping=False, random_state=seed)
        estimator.fit(x, y)
        return cls(estimator, FEATURE_NAMES, CLASSES,
                   tuple(sorted({_key(g) for g in gear_sets})), int(x.shape[0]),
                   project_version(), sklearn.__version__,
                   {"seed": seed, "max_iter": max_iter, "learning_rate": learning_rate,
                    "max_leaf_nodes": max_leaf_nodes, "min_samples_leaf": min_samples_leaf,
                    "l2_regularization": l2_regularization})

    # ----------------------------------------------------------------------------------------
    def predict_proba(self, features: np.ndarray) -> np.ndarray:
        """Class probabilities, shape (n, len(CLASSES)), columns in the order of :data:`CLASSES`
        (0 for a class absent from training)."""
        x = _checked_matrix(features, self.feature_names, "features")
        raw = self.estimator.predict_proba(x)
        out = np.zeros((x.shape[0], len(self.classes)))
        for j, c in enumerate(self.estimator.classes_):
            out[:, self.classes.index(c)] = raw[:, j]
        return out

    def predict(self, features: np.ndarray) -> list[str]:
        """The most probable class of each row."""
        p = self.predict_proba(features)
        return [self.classes[i] for i in np.argmax(p, axis=1)]

    def check_unseen(self, gear_sets: Iterable[GearSetKey], where: str | None = None) -> None:
        """Refuse an evaluation on gear sets the model was trained on.

        Raises
        ------
        InputError
            Naming the shared gear sets (``where``: the evaluation dataset).
        """
        shared = sorted({_key(g) for g in gear_sets} & set(self.trained_gear_sets))
        if shared:
            raise InputError(
                f"{len(shared)} gear set(s) of the evaluation were in the training set "
                f"(sun, planet, ring teeth, planets): {shared}; evaluate on gear sets the "
                "model has never seen, or split by gear set (split_by_gear_set)", where)

    # ----------------------------------------------------------------------------------------
    def metadata(self) -> dict[str, Any]:
        """What ``model.json`` holds."""
        return {"format": MODEL_FORMAT, "format_version": MODEL_FORMAT_VERSION,
                "feature_names": list(self.feature_names), "classes": list(self.classes),
                "trained_gear_sets": [list(g) for g in self.trained_gear_sets],
                "training_records": self.training_records,
                "project_version": self.project_version,
                "sklearn_version": self.sklearn_version, "settings": self.settings}

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the model (zip of ``model.json`` and ``estimator.joblib``), atomically."""
        import joblib

        blob = io.BytesIO()
        joblib.dump(self.estimator, blob)
        with atomic_files(path) as (fh,), zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("model.json", json.dumps(self.metadata(), indent=2))
            z.writestr("estimator.joblib", blob.getvalue())

    @classmethod
    def load(cls, path: str | os.PathLike[str], *,
             feature_names: Sequence[str] = FEATURE_NAMES,
             version: str | None = None) -> LearnedAttributor:
        """Read a saved model, refused unless it matches this code.

        Parameters
        ----------
        path : path-like
        feature_names : sequence of str
            The features this code computes (default :data:`FEATURE_NAMES`).
        version : str, optional
            The project version required (default: the installed one, :func:`project_version`).

        Raises
        ------
        InputError
            Not a model file; or its feature list, project version or scikit-learn version
            differs from this code's (the message names the file and the difference). Nothing
            is unpickled in those cases.
        """
        import joblib

        sklearn, _ = _sklearn()
        where = str(path)
        try:
            with zipfile.ZipFile(path) as z:
                meta = json.loads(z.read("model.json"))
                _check_metadata(meta, list(feature_names), version or project_version(),
                                sklearn.__version__, where)
                estimator = joblib.load(io.BytesIO(z.read("estimator.joblib")))
        except FileNotFoundError as exc:
            raise InputError("no such model file: give the path `LearnedAttributor.save` wrote",
                             where) from exc
        except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as exc:
            raise InputError(f"not a saved sidebands model ({exc}): give a file written by "
                             "LearnedAttributor.save", where) from exc
        return cls(estimator, tuple(meta["feature_names"]), tuple(meta["classes"]),
                   tuple(_key(g) for g in meta["trained_gear_sets"]),
                   int(meta["training_records"]), meta["project_version"],
                   meta["sklearn_version"], dict(meta.get("settings") or {}))


def _check_metadata(meta: Any, feature_names: list[str], version: str, sklearn_version: str,
                    where: str) -> None:
    if not isinstance(meta, dict) or meta.get("format") != MODEL_FORMAT:
        raise InputError(f"model.json does not describe a {MODEL_FORMAT}: give a file written by "
                         "LearnedAttributor.save", where)
    if meta.get("format_version") != MODEL_FORMAT_VERSION:
        raise InputError(f"model format version {meta.get('format_version')!r}, this code reads "
                         f"{MODEL_FORMAT_VERSION}: retrain the model", where)
    saved = list(meta.get("feature_names") or [])
    if saved != feature_names:
        raise InputError(f"the model's feature list differs from this code's: "
                         f"{_first_difference(saved, feature_names)}; retrain the model with "
                         "this version", where)
    if meta.get("project_version") != version:
        raise InputError(f"the model was trained with sidebands {meta.get('project_version')!r}, "
                         f"this is {version!r}: retrain it with this version", where)
    if meta.get("sklearn_version") != sklearn_version:
        raise InputError(f"the model was saved by scikit-learn {meta.get('sklearn_version')!r}, "
                         f"this is {sklearn_version!r} (its pickles are not portable across "
                         "versions): retrain it, or install that scikit-learn", where)


def _first_difference(saved: list[str], current: list[str]) -> str:
    for i, (a, b) in enumerate(zip(saved, current, strict=False)):
        if a != b:
            return f"feature {i} is {a!r} in the model and {b!r} here"
    if len(saved) != len(current):
        extra = saved[len(current):] or current[len(saved):]
        return (f"the model has {len(saved)} features and this code {len(current)} "
                f"(first unmatched: {extra[0]!r})")
    return "none"   # pragma: no cover - only called on a difference


def _checked_matrix(features: np.ndarray, names: Sequence[str], where: str) -> np.ndarray:
    x = np.asarray(features, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(names):
        raise InputError(f"features of shape {x.shape}: give one row of {len(names)} features "
                         "(FEATURE_NAMES) per record", where)
    if not np.all(np.isfinite(x)):
        raise InputError("features hold NaN or infinite values: compute them with "
                         "diagnosis_features", where)
    return x


def _key(g: Iterable[Any]) -> GearSetKey:
    a, b, c, d = (int(v) for v in g)
    return (a, b, c, d)

