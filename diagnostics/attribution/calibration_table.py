"""The fitted calibration table of :mod:`diagnostics.attribution.calibration` (written by
``bench/calibrate.py``; do not edit by hand). Placeholder until the first fit: one block at 1/2."""

TABLE = {
    "version": 1,
    "score": "x = log10(1 + -log10 p_noise)",
    "min_count": 30,
    "margin_split_db": 6.0,
    "source": "placeholder (no fit yet)",
    "strata": {"all": [{"x_lo": 0.0, "x_hi": 0.0, "right": 0, "n": 0, "p": 0.5}]},
}
