"""Every threshold of the diagnosis, one frozen, validated settings object.

:func:`diagnostics.diagnosis.diagnose` takes a :class:`DiagnosisSettings` (default: the values
below) and hands it to each stage; nothing in the pipeline uses a number of its own that a reader
could want to change. Each field carries the reason for its value. The defaults are those the
attribution benchmark (``bench/attribution.py``) was designed and scored with: changing one
changes the reports.

Numerical guards (``1e-9`` tolerances on whole orders, ``1e-300`` floors under logarithms) are
not thresholds: they only absorb rounding and stay in the code.

Example
-------
>>> from diagnostics.settings import DiagnosisSettings
>>> strict = DiagnosisSettings(strong_line_db=15.0)
>>> strict.max_shift(4)
10
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, model_validator

Fraction01 = Annotated[float, Field(gt=0.0, lt=1.0)]
PositiveFloat = Annotated[float, Field(gt=0.0)]
PositiveInt = Annotated[int, Field(ge=1)]
Decibels = Annotated[float, Field(gt=0.0, le=100.0)]


class DiagnosisSettings(BaseModel):
    """The thresholds of every stage of the diagnosis (see the comment above each field).

    Immutable (``frozen``), strictly typed (no strings coerced to numbers) and validated: every
    field has its allowed range, and the orderings the detector relies on (faint < weak <=
    strong, AM fraction < FM fraction) are checked.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)

    # --- speed and angle (diagnostics.orders.tachometer) -----------------------------------
    #: Hysteresis thresholds, as fractions of the way from the low to the high state level: an
    #: edge passes from below 30 % to above 70 %, so noise chatter under 40 % of the pulse height
    #: makes no edge (MATLAB ``tachorpm``'s default band).
    tachometer_hysteresis: tuple[Fraction01, Fraction01] = (0.3, 0.7)
    #: An interval shorter than half the local median interval holds a spurious pulse (an
    #: electrical spike), since a real speed does not double between two pulses.
    pulse_spike_ratio: Fraction01 = 0.5
    #: An interval within 0.2 median intervals of k >= 2 of them has k - 1 missing pulses (a
    #: worn tape): 20 % is far beyond any speed change between pulses and well short of 50 %.
    pulse_fill_tolerance: Annotated[float, Field(gt=0.0, lt=0.5)] = 0.2
    #: Narrowest knot span (revolutions) of the spline fitted to the tachometer's pulse times:
    #: a shaft's inertia keeps its speed from changing appreciably within two turns, and a
    #: once-per-turn pulse cannot show a faster change anyway (its Nyquist limit is half an
    #: order); how closely the fit follows within that is chosen from the record.
    speed_knot_revolutions: Annotated[float, Field(ge=1.0)] = 2.0

    # --- order tracking and record checks (diagnostics.diagnosis) ----------------------------
    #: Upsampling before the cubic-spline interpolation of order tracking: the amplitude error of
    #: a line at a quarter of the sample rate is then below 0.1 %.
    tracking_upsample: PositiveInt = 4
    #: Sample-rate margin over the highest order analysed: real acquisitions' anti-alias filters
    #: roll off from about 0.45 of the sample rate, so the top line needs 10 % of headroom.
    nyquist_margin: Annotated[float, Field(ge=1.0, le=10.0)] = 1.1
    #: The highest order the sample rate must hold is H_m + (2N + 2) + this many times the
    #: largest member order: the first mesh harmonic's family out to its second-order
    #: sidebands (2 H_x/c), the planet-pass spread, and one member order of margin.
    sample_rate_member_orders: PositiveFloat = 3.0
    #: A sample counts as at a rail when it is within this fraction of the record's range from
    #: its maximum or minimum (rounding of a saturated converter's code, not a tolerance on data).
    clip_rail_tolerance: Fraction01 = 1e-9
    #: More than 0.1 % of the samples at the rails is clipping: a Gaussian-like vibration record
    #: touches its own extremes in one sample each.
    clip_fraction: Fraction01 = 1e-3
    #: ...when at least this many pairs of neighbouring samples sit at a rail (a saturated
    #: amplifier holds the rail for runs of samples; isolated extremes are the signal's own).
    clip_min_runs: PositiveInt = 3
    #: Bins between two lines that must be told apart: the half width of the Hann window's main
    #: lobe (2 bins, Harris 1978), the window of the order spectrum.
    separation_bins: PositiveFloat = 2.0
    #: Below this fraction of the revolutions the farthest judgeable family needs, the record is
    #: refused (it judges nothing); between it and 1 the record is analysed with a warning (the
    #: fit of known orders still separates lines somewhat closer than the window's main lobe).
    #: A family closer to the healthy grid than ``separation_bins`` bins is not judged in the
    #: record.
    refuse_below: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5

    # --- candidate lines and family evidence (diagnostics.attribution.families) -------------
    #: Sideband orders n = 1 .. this fitted: a run-out is a once-per-revolution eccentricity,
    #: whose first harmonic dominates; the second adds evidence, higher ones mostly noise.
    max_sideband_order: PositiveInt = 2
    #: Mesh harmonics l = 1 .. this fitted (when present, see ``harmonic_presence_factor``).
    max_mesh_harmonics: PositiveInt = 3
    #: A mesh harmonic l >= 2 is fitted only when its line stands this many times (29.5 dB)
    #: above the median of its band: a harmonic that weak carries no family line above the floor.
    harmonic_presence_factor: PositiveFloat = 30.0
    #: Planet-pass shifts |k| <= a N + b of each sideband (a, b below): the Hann window of width
    #: 1/N spreads a line over the orders +k (coefficients 1/(4N) at k = N, falling as k^-3),
    #: and 2N + 2 shifts hold all but 0.01-0.03 % of its energy for N = 3..6.
    planet_pass_shift_per_planet: PositiveInt = 2
    planet_pass_shift_extra: Annotated[int, Field(ge=0)] = 2
    #: A line at more than this many times N window shifts from its sideband's centre is no
    #: evidence (it is still fitted): the Hann window of width 2 pi/N has its main lobe within
    #: |k| < 2N, and beyond it the coefficients are 30 dB or more under the centre line, so a
    #: line there stronger than the family's centre is not a run-out's (issue 11, Build 3).
    plausible_shift_per_planet: PositiveInt = 2
    #: Candidates are listed this many shifts beyond the planet-pass spread, then kept when they
    #: fall inside the fitted band (a negative sideband shifted up may still be in it).
    candidate_extra_shifts: Annotated[int, Field(ge=0)] = 2
    #: The fitted band of a harmonic reaches this many orders beyond its farthest candidate, so
    #: that every candidate has residual bins on both sides for its local floor.
    band_margin_orders: PositiveFloat = 1.0
    #: A harmonic is fitted only when its band ends this many orders below the angle grid's
    #: Nyquist order (the anti-alias filter's transition band lies just below it).
    harmonic_headroom_orders: PositiveFloat = 2.0
    #: Bins within this many resolution bins of an order are that order (half a bin: the DFT of a
    #: whole number of revolutions puts a whole order exactly on a bin).
    line_half_width_bins: PositiveFloat = 0.5
    #: Candidates of two members closer than this many resolution bins cannot be told apart by a
    #: fit of this record: they are fitted as one shared line, and two members' families whose
    #: fractional orders are this close coincide in the record (judged as Z_s = Z_p ones are).
    merge_bins: PositiveFloat = 1.0
    #: Each line is judged against the residual within this many orders of it (the local floor of
    #: a cell-averaging CFAR: phase-noise skirts make the floor of an order spectrum non-white).
    noise_window_orders: PositiveFloat = 0.5
    #: ...when that window leaves at least this many degrees of freedom (else the band's floor):
    #: fewer make the local variance itself too noisy (chi-square with 2 x 8 dof: +/- 35 %).
    min_noise_dof: PositiveInt = 8
    #: No line is judged against a floor below this fraction of the mesh line (-90 dB): the
    #: spurious-free range of a good 24-bit acquisition and of the order tracking.
    dynamic_range: Fraction01 = 3e-5
    #: What a detected family explains of every line of a weaker member in its mesh harmonic's
    #: band, as a fraction of the power of its significant lines there (-40 dB): the products
    #: its fit leaves (AM x FM, planet-pass windows that are not Hann, drift of amplitude and
    #: speed, the dynamics' coupling of one gear's modulation into the others' meshes). Measured
    #: on strong single faults of the simulator (both gear sets of the dataset spec, sun and
    #: planet run-outs of 20-30 um, 24 records): the other member's lines standing 6 dB or more
    #: over the noise reached -45.9 dB of the faulty family's power (most -55 to -85 dB); -40 dB
    #: keeps 6 dB over the largest, and a second fault whose lines are within 27 dB of the first
    #: family's power still stands 13 dB clear of it.
    intermodulation_floor: Fraction01 = 1e-4

    # --- detection of a family (diagnostics.attribution.families.detection) ------------------
    #: One first-order line this far above its local floor detects the family: under Rayleigh
    #: noise 13 dB is passed with probability exp(-20) by one line; the margin is for the
    #: phase-noise skirts, which are not Rayleigh.
    strong_line_db: Decibels = 13.0
    #: ...or min_weak_lines first-order lines at least this far above it (two of ~150 pass 11 dB
    #: with ~1e-7 under noise).
    weak_detection_db: Decibels = 11.0
    min_weak_lines: Annotated[int, Field(ge=2)] = 2
    #: ...or min_faint_lines at least this far above it: a planet-pass spread family puts
    #: comparable energy in several lines, and four lines at 8 dB (each 1.8e-3 under noise)
    #: among ~80 happen by chance ~2e-5.
    faint_detection_db: Decibels = 8.0
    min_faint_lines: Annotated[int, Field(ge=2)] = 4
    #: ...or the summed power of its K strongest first-order lines, K in this tuple, has a noise
    #: probability of at most energy_false_alarm (an energy detector, Bonferroni over the K); the
    #: held member's summed change against a baseline is judged the same way.
    energy_top_k: tuple[PositiveInt, ...] = (2, 4, 8)
    #: Per family, so about 3e-4 per record for three members: 60 times under the 2 % false-alarm
    #: target, the rest left as margin for the non-Rayleigh phase-noise skirts.
    energy_false_alarm: Fraction01 = 1e-4
    #: Lines this far above their floor are significant: they are the evidence, the family's
    #: energy and the lines its envelope is built from (no healthy family's line passed 10.7 dB
    #: on the 336 families of the benchmark's healthy records).
    significant_line_db: Decibels = 10.0
    #: Strongest significant lines listed as the evidence of an attribution.
    evidence_lines: PositiveInt = 8

    # --- planet separation, envelopes, AM/FM (diagnostics.attribution.planet_separation) -----
    #: Points per revolution of the envelope grid: the envelope about the mesh order holds offsets
    #: within the fitted band (under 30 orders), so 128 points (64 orders) sample it unaliased.
    envelope_points_per_rev: Annotated[int, Field(ge=8)] = 128
    #: The healthy envelope and the planet-separated spectra cover this many orders either side of
    #: the mesh order: the planet-pass lines H_m + k that carry the windows' shape.
    envelope_band_orders: PositiveFloat = 12.0
    #: DFT bins within this many bins of a family line hold its energy in a planet-separated
    #: spectrum (the window's leakage spreads each line over its neighbours).
    near_line_bins: PositiveFloat = 1.5
    #: AM/FM is judged in the windows of the planets holding at least this fraction of the
    #: largest share (the modulated ones; the others hold leakage of other mesh phases).
    modulated_share_of_top: Fraction01 = 0.5
    #: A planet is named when its window holds this many times the family energy of any other
    #: planet's: the dynamics spread a planet's modulation over its neighbours' meshes (the
    #: faulty planet's share is 1.5-3 times 1/N in the benchmark, the runner-up's about 1/N).
    planet_share_factor: Annotated[float, Field(gt=1.0)] = 1.2
    #: Coinciding sun and planet families (Z_s = Z_p) are the sun's when every share is below
    #: this many times 1/N: the modulation is spread evenly over the planets.
    sun_share_factor: Annotated[float, Field(gt=1.0)] = 1.25
    #: Formerly the confidence kept when coinciding families were told apart by the planet-pass
    #: windows. A confidence is now the detection probability alone and a coincidence is
    #: reported in the attribution's ``coincides_with`` (and ``decided_by``); the field is kept,
    #: with no effect, so that settings written for earlier versions still load.
    coincidence_confidence: Fraction01 = 0.8
    #: FM fraction of the envelope below which the modulation is called AM...
    fm_fraction_am: Fraction01 = 0.3
    #: ...and above which FM (between the two: am+fm).
    fm_fraction_fm: Fraction01 = 0.7

    # --- baseline comparison of the held member (diagnostics.attribution.baseline) ------------
    #: A grid line changed when what the common gain and slope leave of its change is at least
    #: this fraction of the mesh line (-72 dB), whatever the noise: a guard against the
    #: second-order differences of two healthy records the fit cannot take out (between
    #: simulated healthy records 1-5 % apart in speed and 20 % in load at most 1.6e-4, on small
    #: lines of the dynamic response at H_m +/- 2 and +/- 6); a held ring's change of shape
    #: reaches it from about 10 um (3.5e-4 per 10 um on the planet-pass lines next to the mesh)...
    baseline_min_change: Fraction01 = 0.00025
    #: ...and by this many times its own noise (the two records' noise less the part the fitted
    #: gain and slope absorbed): the studentised residual of a noise-only line has
    #: z^2 ~ Exp(1), so it passes 4.5 with exp(-20) = 2e-9.
    baseline_min_z: PositiveFloat = 4.5
    #: Changed lines needed to report a held member's run-out: one line can move with the load
    #: (or the summed change of the lines over the floor, an energy detector at
    #: energy_false_alarm over energy_top_k).
    baseline_min_lines: PositiveInt = 2
    #: The SNR of a change is reported at most this high (a noise-free record's is infinite).
    baseline_snr_cap_db: PositiveFloat = 300.0
    #: A record louder or quieter than its baseline by more than this fraction (the common gain
    #: of their grid lines, taken out before the held member is judged) is noted in the
    #: warnings: an observation of the load or the sensor's mounting, never a fault.
    baseline_gain_note: Fraction01 = 0.1
    #: The fitted slope of the lines' gain over a band, ``s`` in ``g (1 + s u_k)``, stands for a
    #: speed a fraction ``r`` off moving the lines across the housing's transfer function: its
    #: magnitude changes over the band by at most ``d ln|H| / d ln f ~ Q`` of a resonance per
    #: unit ``r u_k``, so ``s`` has a Gaussian prior of scale ``baseline_slope_per_speed |r| +
    #: baseline_slope_floor`` (``r`` the records' measured speed ratio less one): with equal
    #: speeds the slope cannot take out a held member's change of shape. 10 is the Q of a
    #: well-damped housing mode (5 % damping)...
    baseline_slope_per_speed: PositiveFloat = 10.0
    #: ...and this much slope is allowed at equal speeds, for another load (a change of a few
    #: tenths of a per cent over a band of u_k up to about 0.2; none of the blind generator's 35
    #: healthy pairs within 2 % of speed is reported with it).
    baseline_slope_floor: PositiveFloat = 0.05

    # --- long records (diagnostics.segmented) ------------------------------------------------
    #: A record longer than this many samples is diagnosed in segments of about this length, and
    #: their reports combined (docs/diagnostics.md, "Long records"): 2**23 samples (164 s at
    #: 51.2 kHz) keep the peak memory of read + diagnose at about 1 GB whatever the length
    #: (bench/long_records.py), and hold hundreds of carrier revolutions, many times what the
    #: resolution check asks of the benchmark's gear sets. At least 2**16 (1.3 s at 51.2 kHz).
    max_segment_samples: Annotated[int, Field(ge=2**16)] = 2**23

    # --- hostile input (diagnostics.recordings, diagnostics.bounded_parse) --------------------
    #: A file may decode (inflate) to at most this many times its own size, or one segment of
    #: float64 samples (``max_segment_samples`` x 8 bytes, 64 MiB) when that is more: sample
    #: data compresses 1.5-4 times (zstd on sample text, zlib on doubles), so 16 leaves room
    #: for quiet and quantised records, while a decompression bomb inflates 1000-30000 times.
    #: Checked from the declared sizes before anything is inflated and while it is.
    max_inflation_ratio: Annotated[float, Field(ge=1.0)] = 16.0
    #: Largest uncompressed MCAP chunk: writers use 1-4 MiB (our writer 4 MiB, the ``mcap``
    #: library 1 MiB), and the library holds a whole chunk's records as Python objects (a
    #: 16 MiB chunk of the smallest messages is about 130 MB of them).
    max_mcap_chunk_bytes: Annotated[int, Field(ge=2**20)] = 2**24
    #: Most objects a file may declare where each costs the reader memory before a sample is
    #: read: MCAP channels, schemas and metadata records, TDMS objects in one segment, HDF5
    #: items at the root. An acquisition has tens of channels, a large test rig hundreds.
    max_file_objects: PositiveInt = 4096
    #: Most object listings of a TDMS file, all segments together (a segment lists the objects
    #: it changes; npTDMS keeps about 2 kB per listing): 10 min of DAQmx logging at 10 writes
    #: per second relisting 8 channels is 48 000.
    max_object_listings: PositiveInt = 2**18
    #: Largest MCAP metadata, schema or channel record, bytes: the scenario JSON is a few kB,
    #: a ROS 2 message definition tens of kB.
    max_metadata_bytes: Annotated[int, Field(ge=2**16)] = 2**20
    #: Deepest nesting of brackets in JSON and TOML text (form fields, bodies, MCAP metadata):
    #: a scenario nests 3 deep; Python's parsers recurse once per level.
    max_nesting_depth: Annotated[int, Field(ge=8)] = 64
    #: Longest run of digits in a number of JSON or TOML text: float64 holds 17 significant
    #: digits, and Python refuses integers of more than 4300 (int_max_str_digits).
    max_number_digits: Annotated[int, Field(ge=20, le=4300)] = 100

    # --- facts checked against the record (diagnostics.diagnosis, diagnostics.orders.mesh_lines)
    #: A tachometer's speed within this fraction of the declared one agrees with it (speed
    #: drift and a rounded declaration)...
    speed_note_tolerance: Fraction01 = 0.005
    #: ...up to this fraction the tachometer's speed is used with a note; beyond it one of the
    #: two facts is wrong (the shaft, the pulse count or the speed) and the record is refused.
    tachometer_speed_tolerance: Fraction01 = 0.05
    #: An expected mesh line is present when it stands this far above the local floor on its
    #: order: a Rayleigh noise bin passes 20 dB with probability exp(-100); a mesh line of any
    #: usable record stands 40-100 dB above it.
    mesh_line_db: Decibels = 20.0
    #: ...and the record shows the declared set when this many of its expected lines are
    #: present: a single line can be a line of another machine at the right place by chance,
    #: the planet-pass pattern (lines N or 1 orders apart) cannot.
    mesh_min_lines: PositiveInt = 2
    #: ...or one line of its harmonic's largest share stands this far above it on its order (a
    #: record whose planet-pass lines are weak): 40 dB on a whole-order bin is no chance line.
    mesh_single_line_db: Decibels = 40.0
    #: Expected lines are those with at least this share of the strongest line's amplitude of
    #: their harmonic (the window's coefficients fall as k^-3 away from the mesh order).
    mesh_line_min_share: Fraction01 = 0.3
    #: The floor of a harmonic's expected lines is the median of the off-grid bins within this
    #: many orders of them.
    mesh_floor_orders: PositiveFloat = 3.0
    #: The strongest peaks near the mesh frequency named when the mesh lines are missing.
    mesh_report_peaks: PositiveInt = 3
    #: Without a tachometer the declared speed is refined within this fraction (0 turns the
    #: refinement and the ridge tracking off): a nameplate or rounded speed is within 3 %.
    speed_search_fraction: Annotated[float, Field(ge=0.0, le=0.2)] = 0.03
    #: Highest degree of the speed profile fitted through the mesh ridge's frames (and, plus one,
    #: of the phase fitted along it): a drift of up to two cycles of a slow oscillation within
    #: the record (a sine of 1 % at order 100 moves the line an order) needs more than the
    #: quadratic of a steady run-up.
    ridge_max_degree: PositiveInt = 6
    #: Frames of the ridge per coefficient of its speed profile, at least (frames of 4
    #: revolutions, half overlapping: a degree-6 profile needs 21, 42 revolutions).
    ridge_frames_per_degree: PositiveInt = 3
    #: The ridge's profile is raised from a quadratic only while the frames' highest expected
    #: line stays farther than this RMS from it (orders): a frame's speed is read in steps of a
    #: sixteenth of an order there (a quarter of a 4-revolution frame's bin), 0.018 RMS, so a
    #: steady record keeps its quadratic and a drifting one gets the degree it needs.
    ridge_residual_orders: PositiveFloat = 0.05
    #: A record refused for missing mesh lines, without a tachometer, is searched this far
    #: around the speed used for the speed at which they would be there (named in the message).
    speed_hint_fraction: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.6
    #: A baseline's mean speed within this fraction of the record's is the same operating
    #: point; beyond, its grid lines are another machine state's and it is refused.
    baseline_speed_tolerance: Fraction01 = 0.05

    @model_validator(mode="after")
    def _orderings(self) -> DiagnosisSettings:
        lo, hi = self.tachometer_hysteresis
        if not lo < 0.5 < hi:
            raise ValueError(f"tachometer_hysteresis = {self.tachometer_hysteresis}: the edge "
                             "instant is the 50 % crossing, so give lower < 0.5 < upper")
        if not self.faint_detection_db < self.weak_detection_db <= self.strong_line_db:
            raise ValueError("detection levels must satisfy faint_detection_db < "
                             "weak_detection_db <= strong_line_db")
        if not self.fm_fraction_am < self.fm_fraction_fm:
            raise ValueError("fm_fraction_am must be below fm_fraction_fm")
        if not self.energy_top_k or list(self.energy_top_k) != sorted(set(self.energy_top_k)):
            raise ValueError(f"energy_top_k = {self.energy_top_k}: give increasing whole numbers")
        return self

    def max_shift(self, n_planets: int) -> int:
        """Planet-pass shifts ``|k|`` of each sideband fitted: ``2 N + 2`` by default."""
        return self.planet_pass_shift_per_planet * n_planets + self.planet_pass_shift_extra


#: The settings :func:`diagnostics.diagnosis.diagnose` uses when given none.
DEFAULT_SETTINGS = DiagnosisSettings()
