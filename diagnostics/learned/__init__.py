"""A learned baseline beside the rule-based attribution: features, a classifier, a split by gear set.

:mod:`~diagnostics.learned.features` turns a diagnosis into a fixed, named feature vector,
:mod:`~diagnostics.learned.model` fits, saves and loads a gradient-boosting classifier of it
(refusing a file of another feature list or version), and :mod:`~diagnostics.learned.dataset`
reads a dataset directory (``sidebands dataset``) and splits it by gear set. Needs scikit-learn
(``pip install 'sidebands[dataset]'``). See ``docs/learned-baseline.md``.
"""

from diagnostics.lazy_exports import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("FEATURE_NAMES", "MEMBER_FEATURES", "INDICATOR_FEATURES",
                     "diagnosis_features"), "diagnostics.learned.features"),
    **dict.fromkeys(("CLASSES", "GearSetKey", "LearnedAttributor", "project_version"),
                    "diagnostics.learned.model"),
    **dict.fromkeys(("DatasetFeatures", "RecordResult", "read_manifest", "gear_set_of",
                     "dataset_records", "dataset_features", "record_features",
                     "split_by_gear_set", "check_disjoint"), "diagnostics.learned.dataset"),
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
