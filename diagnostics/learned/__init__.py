"""A learned baseline beside the rule-based attribution: features, a classifier, a split by gear set.

:mod:`~diagnostics.learned.features` turns a diagnosis into a fixed, named feature vector,
:mod:`~diagnostics.learned.model` fits, saves and loads a gradient-boosting classifier of it
(refusing a file of another feature list or version), and :mod:`~diagnostics.learned.dataset`
reads a dataset directory (``sidebands dataset``) and splits it by gear set. Needs scikit-learn
(``pip install 'sidebands[dataset]'``). See ``docs/learned-baseline.md``.
"""
