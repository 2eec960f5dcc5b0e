"""The diagnosis settings: one frozen object, every field validated."""

from __future__ import annotations

import pydantic
import pytest

from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings

#: One value outside its allowed range for every field, and why it cannot be used.
INVALID: dict[str, object] = {
    "tachometer_hysteresis": (0.6, 0.7),        # the 50 % edge instant must lie inside the band
    "pulse_spike_ratio": 1.0,                   # every interval would be a spike
    "pulse_fill_tolerance": 0.5,                # 1.5 intervals would be both 1 and 2 of them
    "speed_knot_revolutions": 0.5,              # knots closer than a turn follow its pulses
    "tracking_upsample": 0,
    "nyquist_margin": 0.9,                      # below Nyquist itself
    "sample_rate_member_orders": 0.0,
    "clip_rail_tolerance": 0.0,
    "clip_fraction": 1.0,                       # every record would be clipped
    "clip_min_runs": 0,
    "separation_bins": -2.0,
    "refuse_below": 1.5,                        # refusing records long enough to warn about
    "max_sideband_order": 0,                    # no sideband, no family
    "max_mesh_harmonics": 0,
    "harmonic_presence_factor": 0.0,
    "planet_pass_shift_per_planet": 0,
    "planet_pass_shift_extra": -1,
    "candidate_extra_shifts": -1,
    "band_margin_orders": 0.0,
    "harmonic_headroom_orders": -1.0,
    "line_half_width_bins": 0.0,
    "merge_bins": 0.0,
    "plausible_shift_per_planet": 0,            # no shift at all: only k = 0 lines
    "noise_window_orders": 0.0,
    "min_noise_dof": 0,
    "dynamic_range": 2.0,                       # a floor above the mesh line
    "intermodulation_floor": 1.0,               # a family explaining all of another's power
    "strong_line_db": 0.0,
    "weak_detection_db": 14.0,                  # above the strong-line level
    "min_weak_lines": 1,                        # one weak line is not "several"
    "faint_detection_db": 11.0,                 # not below the weak level
    "min_faint_lines": 1,
    "energy_top_k": (4, 2),                     # not increasing
    "energy_false_alarm": 0.0,
    "significant_line_db": -3.0,
    "evidence_lines": 0,
    "envelope_points_per_rev": 4,               # too coarse for the envelope's bandwidth
    "envelope_band_orders": 0.0,
    "near_line_bins": 0.0,
    "modulated_share_of_top": 0.0,
    "planet_share_factor": 1.0,                 # a planet equal to its runner-up named
    "sun_share_factor": 0.9,                    # below an even split
    "coincidence_confidence": 1.5,
    "fm_fraction_am": 0.8,                      # above the FM fraction
    "fm_fraction_fm": 1.0,
    "baseline_min_change": 0.0,
    "baseline_min_z": 0.0,
    "baseline_min_lines": 0,
    "baseline_snr_cap_db": 0.0,
    "baseline_gain_note": 1.0,                  # a fraction
    "baseline_slope_per_speed": 0.0,
    "baseline_slope_floor": 0.0,
    "max_segment_samples": 1000,
    "max_inflation_ratio": 0.5,                 # a file may always decode to itself
    "max_mcap_chunk_bytes": 1000,
    "max_file_objects": 0,
    "max_object_listings": 0,
    "max_metadata_bytes": 100,
    "max_nesting_depth": 2,                     # a scenario nests 3 deep
    "max_number_digits": 5000,                  # beyond Python's int_max_str_digits
    "speed_note_tolerance": 1.5,                # a fraction
    "tachometer_speed_tolerance": -0.1,
    "mesh_line_db": float("nan"),
    "mesh_min_lines": 0,
    "mesh_single_line_db": float("inf"),
    "mesh_line_min_share": 1.5,
    "mesh_floor_orders": 0.0,
    "mesh_report_peaks": 0,
    "speed_search_fraction": 0.5,               # beyond the 20 % a declaration can be off
    "ridge_max_degree": 0,                      # a profile of no coefficient
    "ridge_frames_per_degree": 0,               # no frame per coefficient
    "ridge_residual_orders": 0.0,               # no frame is read exactly
    "speed_hint_fraction": 1.0,
    "baseline_speed_tolerance": 2.0,
}


def test_every_field_has_an_invalid_case() -> None:
    """The table below covers every threshold: a new field must say what it refuses."""
    assert set(INVALID) == set(DiagnosisSettings.model_fields)


@pytest.mark.parametrize(("field", "value"), list(INVALID.items()))
def test_every_field_is_validated(field: str, value: object) -> None:
    """A threshold outside its physical range is refused when the settings are made."""
    with pytest.raises(pydantic.ValidationError, match=field):
        DiagnosisSettings(**{field: value})


def test_the_defaults_are_valid_and_shared() -> None:
    """The default object is what the pipeline uses when given none; it validates itself."""
    assert DiagnosisSettings.model_validate(DEFAULT_SETTINGS.model_dump()) == DEFAULT_SETTINGS


def test_settings_are_frozen() -> None:
    """A stage cannot change a threshold for the stages after it."""
    with pytest.raises(pydantic.ValidationError, match="frozen"):
        DEFAULT_SETTINGS.strong_line_db = 20.0  # type: ignore[misc]


def test_settings_are_strict_and_closed() -> None:
    """A string is not coerced to a number, and a misspelt field is an error, not ignored."""
    with pytest.raises(pydantic.ValidationError):
        DiagnosisSettings(strong_line_db="13")  # type: ignore[arg-type]
    with pytest.raises(pydantic.ValidationError, match="extra"):
        DiagnosisSettings(strong_line=13.0)  # type: ignore[call-arg]


def test_the_planet_pass_spread_is_2n_plus_2() -> None:
    """A Hann window of width 1/N spreads a line over |k| <= 2N + 2 planet-pass shifts."""
    assert [DEFAULT_SETTINGS.max_shift(n) for n in (3, 4, 5)] == [8, 10, 12]


def test_the_documentation_lists_every_setting_with_its_default() -> None:
    """docs/diagnostics.md has one row per field, with the default the code uses."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "diagnostics.md").read_text()
    for name, field in DiagnosisSettings.model_fields.items():
        assert f"| `{name}` | `{field.default!r}` |" in doc, name
