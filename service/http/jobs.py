"""The CPU-bound jobs the routes hand to the worker pool, and the workers' warm-up.

Every function here runs in a worker process (:mod:`service.http.pool`): module-level, so it
pickles by reference, with small arguments (paths of spooled files, parsed JSON) and results the
route can send as they are (JSON bytes, or the path of an output file). Bad input raises
:class:`~diagnostics.errors.InputError`, which crosses the pipe with its ``where`` and ``supply``.
"""

from __future__ import annotations

import contextlib
import json
import math
import tempfile
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from diagnostics.errors import InputError

#: The bundled example recording (``examples/recordings/README.md`` says how it was made):
#: diagnosed by every worker at warm-up, offered by ``make run`` and the page.
EXAMPLE_RECORDING = Path(__file__).resolve().parents[2] / "examples" / "recordings" / \
    "planet1-runout.mcap"
#: Orders either side of the mesh order in the spectrum of ``include=spectrum`` (as the plot).
SPECTRUM_HALF_WIDTH_ORDERS = 25.0
#: Kept record of the warm-up simulation (s): long enough to run every integrator kernel.
WARMUP_SIMULATION_S = 0.05


@dataclass(frozen=True)
class SimulationBounds:
    """The limits of one simulation request (from the service settings)."""

    max_duration_s: float
    max_samples: int
    max_steps: int


@dataclass(frozen=True)
class SimulationOutput:
    """A simulated recording written to the spool directory."""

    path: str
    format: str
    samples: int
    duration_s: float
    warnings: tuple[str, ...]


# -- diagnoses --------------------------------------------------------------------------------

def diagnose_job(record_path: str, gear_tables: dict[str, Any] | None,
                 baseline_path: str | None = None, *, record_name: str = "file",
                 baseline_name: str = "baseline", source: str | None = None,
                 topic: str | None = None, axis: str | None = None,
                 sample_rate_hz: float | None = None, channel: str | int | None = None,
                 tachometer_channel: str | int | None = None, units: str | None = None,
                 include_spectrum: bool = False) -> bytes:
    """Diagnose a spooled upload; the contract's report as JSON bytes (plus the spectrum if asked).

    The use case of ``sidebands diagnose`` (:func:`service.usecases.diagnose_source`) on the
    spool files, read from their paths (in pieces, bounded memory) and called by their form
    field rather than by their spool path.

    Parameters
    ----------
    record_path, baseline_path : str
        Spooled uploads (the format is sniffed from their bytes).
    gear_tables : dict, optional
        The ``gearset`` form field: ``[gearset]``, ``[operating]`` and ``[sensor]`` tables.
    record_name, baseline_name : str
        What error messages call the two uploads (the form field and the client's file name).
    source : str, optional
        ``record.source`` of the report (the client's file name; the spool path means nothing).
    topic, axis : str, optional
        MCAP channel and ROS 2 Imu axis.
    sample_rate_hz, channel, tachometer_channel, units : optional
        Read options of MAT, TDMS, WAV and text files (both records), as the CLI's flags.
    include_spectrum : bool
        Add ``spectrum`` (:func:`spectrum_view`) for the page.

    Raises
    ------
    InputError
        Anything unreadable or unusable, named by ``record_name`` / the gear-set key.
    """
    from service.usecases import diagnose_source

    with _in_form_field(gear_tables is not None):
        # The spool paths themselves: read from a path, a record of any length is read in
        # pieces in bounded memory (docs/recordings.md, "Long records"); ``name`` is what the
        # messages call it, never the spool path.
        result = diagnose_source(Path(record_path), gear_tables,
                                 baseline=None if baseline_path is None else Path(baseline_path),
                                 name=record_name, baseline_name=baseline_name, topic=topic,
                                 axis=axis, sample_rate_hz=sample_rate_hz, channel=channel,
                                 tachometer_channel=tachometer_channel, units=units)
    report = result.report.model_copy(update={"record": result.report.record.model_copy(
        update={"source": source})})
    raw = report.model_dump_json().encode()
    if not include_spectrum:
        return raw
    view = json.dumps(spectrum_view(result), allow_nan=False, separators=(",", ":")).encode()
    return raw[:-1] + b',"spectrum":' + view + b"}"


def spectrum_view(diagnosis: Any, half_width_orders: float = SPECTRUM_HALF_WIDTH_ORDERS) -> dict:
    """The order spectrum about the mesh order and every family's candidate lines (for the page).

    The same data the annotated plot (:mod:`diagnostics.plot`) draws: the Hann order spectrum
    (peak amplitudes, zero-padded twice) within ``half_width_orders`` of ``H_m``, and for each
    member the candidate sideband orders ``l H_m +/- n H_x/c + k`` that fall in that band with
    their fitted amplitude and SNR against the local floor.
    """
    import numpy as np

    report, spec = diagnosis.report, diagnosis.spectrum
    hm = report.orders.mesh
    lo, hi = hm - half_width_orders, hm + half_width_orders
    band = (spec.orders > lo) & (spec.orders < hi)
    families = []
    for member, family in diagnosis.families.items():
        lines = [{"order": r.candidate.order, "label": r.candidate.label,
                  "harmonic": r.candidate.harmonic, "n": r.candidate.n,
                  "amplitude": _finite(r.amplitude), "snr_db": _finite(r.snr_db),
                  "shared": bool(r.shared)}
                 for r in family.readings if lo < r.candidate.order < hi]
        families.append({"member": member, "order": family.member_order,
                         "judgeable": bool(family.judgeable), "detected": bool(family.detected),
                         "lines": lines})
    return {
        "reference_shaft": report.record.reference_shaft,
        "window": spec.window,
        "amplitude_kind": spec.amplitude_kind,
        "mesh_order": hm,
        "orders": [float(x) for x in np.asarray(spec.orders[band], dtype=float)],
        "amplitudes": [float(x) for x in np.asarray(spec.amplitude[band], dtype=float)],
        "families": families,
    }


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@contextlib.contextmanager
def _in_form_field(active: bool) -> Iterator[None]:
    """Say that a key at fault (``gearset.fixed``) is in the form field ``gearset``."""
    try:
        yield
    except InputError as exc:
        if not active or not exc.where or not exc.where.startswith(_TABLES):
            raise
        raise type(exc)(exc.reason, f"{exc.where} (form field `gearset`)",
                        supply=exc.supply) from None


_TABLES = ("gearset", "operating", "sensor")


# -- simulations ------------------------------------------------------------------------------

def simulate_job(scenario_data: Any, format: str, out_dir: str, bounds: SimulationBounds, *,
                 duration_s: float | None = None, mesh_forces: bool = False) -> SimulationOutput:
    """Validate a JSON scenario, check it against the bounds, simulate and write the recording.

    The use case of ``sidebands simulate`` (:func:`service.usecases.simulate_to_path`), after
    the service's own, tighter bounds (:func:`check_simulation_bounds`).

    Raises
    ------
    InputError
        An invalid scenario (the key named), or a record past the bounds (duration, samples, or
        integrator steps, each with its limit and what would fit).
    """
    from service.usecases import as_scenario, simulate_to_path

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scenario = as_scenario(scenario_data)
        check_simulation_bounds(scenario, bounds, duration_s=duration_s,
                                mesh_forces=mesh_forces)
        path = Path(out_dir) / f"simulation.{format}"
        record = simulate_to_path(scenario, path, duration_s=duration_s, mesh_forces=mesh_forces)
    return SimulationOutput(str(path), format, record.n_samples, record.duration_s,
                            tuple(dict.fromkeys(str(w.message) for w in caught)))


def check_simulation_bounds(scenario: Any, bounds: SimulationBounds, *,
                            duration_s: float | None = None, mesh_forces: bool = False) -> None:
    """Refuse a simulation past the service's bounds before any integration is done.

    Three limits: the kept duration; the samples written (every channel counted: acceleration,
    tachometer, and ``2 N`` mesh forces when asked for); and the integrator steps, start-up
    transient included, which is the work: ``(T_drop + T) m f_s`` with the step rule and the
    transient criterion of :mod:`simulator.integrator` (``T_drop = ln(1e4)/sigma_min``, the slowest
    modal decay, so a lightly damped model costs more than its record length says).

    Raises
    ------
    InputError
        Naming the limit, the value asked for and what would fit.
    """
    from simulator.integrator import choose_step, transient_duration
    from simulator.model import build_linear_model
    from simulator.modes import highest_natural_frequency_hz
    from simulator.parameters import resolve_physics

    sensor = scenario.sensor
    kept = sensor.duration_s if duration_s is None else duration_s
    where = "duration_s" if duration_s is not None else "sensor.duration_s"
    if not math.isfinite(kept) or kept <= 0:
        raise InputError(f"{kept!r}: give a positive number of seconds", where)
    if kept > bounds.max_duration_s:
        raise InputError(f"{kept:g} s is longer than this service simulates "
                         f"({bounds.max_duration_s:g} s); ask for a shorter record", where)
    channels = 1 + int(sensor.tachometer) + (2 * scenario.gearset.n_planets if mesh_forces else 0)
    samples = round(kept * sensor.sample_rate_hz)
    if samples < 2:
        raise InputError(f"{kept:g} s at {sensor.sample_rate_hz:g} Hz gives {samples} sample(s); "
                         "a record needs at least 2", where)
    if samples * channels > bounds.max_samples:
        fits = bounds.max_samples / channels / sensor.sample_rate_hz
        raise InputError(f"{samples} samples x {channels} channel(s) = {samples * channels} is "
                         f"more than this service writes ({bounds.max_samples}); at "
                         f"{sensor.sample_rate_hz:g} Hz ask for at most {fits:.3g} s", where)
    params = resolve_physics(scenario.gearset, scenario.physics, scenario.model.harmonics)
    model = build_linear_model(scenario.gearset, params, scenario.model.convention)
    options = scenario.model
    if options.step_s is None:
        dt, _ = choose_step(highest_natural_frequency_hz(model), sensor.sample_rate_hz)
    else:
        dt = 1.0 / (max(1, round(1.0 / (options.step_s * sensor.sample_rate_hz)))
                    * sensor.sample_rate_hz)
    try:
        t_drop = transient_duration(model) if options.transient_s is None else options.transient_s
    except ValueError as exc:  # an undamped elastic mode: the start-up never settles
        raise InputError(f"{exc}", "physics") from None
    steps = (t_drop + kept) / dt
    if not math.isfinite(steps) or steps > bounds.max_steps:
        raise InputError(
            f"the model needs {steps:.3g} integrator steps ({t_drop:.3g} s start-up transient + "
            f"{kept:g} s at a {dt:.3g} s step), more than this service runs "
            f"({bounds.max_steps:.3g}); ask for a shorter record, or give model.transient_s or "
            "more damping (physics.mesh_damping_ratio)", where)


# -- modes ------------------------------------------------------------------------------------

def modes_job(scenario_data: Any) -> bytes:
    """The natural modes of a JSON scenario: what ``sidebands modes --json`` prints
    (:func:`service.usecases.modes_report`), as JSON bytes."""
    from service.usecases import modes_report

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # feasibility warnings: the CLI shows them on stderr
        report = modes_report(scenario_data)
    return report.model_dump_json().encode()


# -- warm-up ----------------------------------------------------------------------------------

def warm_up() -> None:
    """Compile or load every numba kernel a request can reach, so no request pays for it.

    Diagnoses the bundled example (MCAP reader, order tracking, order spectrum, attribution,
    synchronous average) and runs a short simulation written and read back as MCAP and as CSV
    (integrator, both writers and parsers). With the numba cache warm this takes a second or
    two; with an empty cache every kernel is compiled (about a minute on an idle machine).
    """
    from diagnostics.diagnosis import diagnose, gear_context
    from diagnostics.recordings import read_recording, write_recording
    from simulator.examples import shipped_scenario
    from simulator.recording import simulate_recording

    with tempfile.TemporaryDirectory(prefix="sidebands-warmup-") as tmp, \
            warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if EXAMPLE_RECORDING.exists():
            record = read_recording(EXAMPLE_RECORDING)
            _ = diagnose(record, gear_context(record)).spectrum
        short = simulate_recording(shipped_scenario(), duration_s=WARMUP_SIMULATION_S)
        for name in ("short.mcap", "short.csv"):
            write_recording(short, Path(tmp) / name)
            read_recording(Path(tmp) / name)
