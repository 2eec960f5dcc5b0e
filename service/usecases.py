"""The use cases of the service: what the command line and the HTTP routes both call.

Each takes its inputs as paths, bytes or binary file objects and parsed tables, and returns an
object (a :class:`~diagnostics.diagnosis.Diagnosis`, the bytes of a recording, a
:class:`ModesReport`); none prints, exits or names a command-line flag or a form field. Bad input
raises :class:`~diagnostics.errors.InputError` saying what is wrong in keys and values, with
``supply`` naming the input that would fix it (``"gearset"``, ``"baseline"``, ``"duration"``...),
so that each front end adds its own wording (the contract, docs/contract.md: exit status 2 on the
command line, 4xx over HTTP).

The diagnosis pipeline and the simulator are imported when a use case first needs them: reading
this module costs only the scenario and mode models, so that a bad file is reported at once.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from pydantic import BaseModel, ConfigDict

from diagnostics.errors import InputError
from simulator.modes import Mode
from simulator.scenario import Scenario, in_file, scenario_from_dict

if TYPE_CHECKING:
    from diagnostics.diagnosis import Diagnosis
    from diagnostics.recordings.recording import Recording
    from simulator.dataset.runner import DatasetResult
    from simulator.dataset.spec import DatasetSpec

#: A recording as a use case takes it: a path, its content, or an open binary file.
RecordSource = str | os.PathLike[str] | bytes | bytearray | memoryview | IO[bytes]


class ModesReport(BaseModel):
    """Natural frequencies of the linear time-invariant model (contract: ``modes --json``).

    ``model_dump()`` is ``{"modes": [{"frequency_hz", "type", "multiplicity"}, ...]}``, ascending,
    rigid-body modes at 0 Hz, one entry per distinct frequency (Section 3.1 of Inalpolat &
    Kahraman 2010; types after Lin & Parker 1999).
    """

    model_config = ConfigDict(frozen=True)

    modes: list[Mode]


def as_scenario(scenario: Scenario | Mapping[str, Any], name: str | None = None) -> Scenario:
    """A validated scenario from a :class:`Scenario` or its tables (parsed TOML or JSON).

    Raises
    ------
    InputError
        Any invalid key, prefixed by ``name`` when given.
    """
    if isinstance(scenario, Scenario):
        return scenario
    return scenario_from_dict(dict(scenario), name)


def modes_report(scenario: Scenario | Mapping[str, Any], *, name: str | None = None) -> ModesReport:
    """Natural modes of a scenario's gear set with its physical parameters.

    Parameters
    ----------
    scenario : Scenario or mapping
    name : str, optional
        The scenario's file name, put in front of error messages.

    Raises
    ------
    InputError
        An invalid scenario or physical parameter (for example a negative mesh stiffness).
    """
    from simulator.modes import natural_modes
    from simulator.parameters import resolve_physics

    scenario = as_scenario(scenario, name)
    try:
        params = resolve_physics(scenario.gearset, scenario.physics, scenario.model.harmonics)
    except InputError as exc:
        raise (in_file(exc, name) if name else exc) from None
    return ModesReport(modes=natural_modes(scenario.gearset, params, scenario.model.convention))


def diagnose_source(source: RecordSource, gear_tables: Mapping[str, Any] | None = None, *,
                    baseline: RecordSource | None = None,
                    baseline_tables: Mapping[str, Any] | None = None, name: str | None = None,
                    baseline_name: str | None = None, topic: str | None = None,
                    axis: str | None = None, sample_rate_hz: float | None = None,
                    channel: str | int | None = None,
                    tachometer_channel: str | int | None = None, units: str | None = None,
                    where: str | None = None, settings: Any = None) -> Diagnosis:
    """Diagnose a recording given as a path, bytes or a binary file object.

    The record is read and diagnosed in segments of ``settings.max_segment_samples`` samples
    (:func:`diagnostics.recordings.segments.read_segments`, :func:`diagnostics.segmented.
    diagnose_segments`), so that a record of any length is diagnosed in bounded memory; a record
    of one segment gets exactly :func:`diagnostics.diagnosis.diagnose`'s report. A baseline is
    read through its first segment.

    Parameters
    ----------
    source : path, bytes or binary file
        A CSV, MCAP, MATLAB ``.mat``, TDMS, WAV or delimited-text recording (the format from a
        path's extension, else sniffed; docs/recordings.md).
    gear_tables : mapping, optional
        ``[gearset]``, ``[operating]`` and ``[sensor]`` tables (a scenario works); default: the
        scenario the recording carries.
    baseline : path, bytes or binary file, optional
        A healthy recording of the same gearbox, to judge the held member against.
    baseline_tables : mapping, optional
        The baseline's tables; default ``gear_tables``, else the baseline's own scenario, else
        the record's context.
    name, baseline_name : str, optional
        What error messages call the record and the baseline when they are not paths.
    topic, axis : str, optional
        MCAP channel, and ROS 2 Imu axis, to read (both records).
    sample_rate_hz, channel, tachometer_channel, units : optional
        For MAT, TDMS, WAV and text files (both records): the rate (Hz) when the file does not
        store it, the acceleration and tachometer channels (name or 0-based index) and the
        acceleration's units (``m/s^2``, ``g``, ``mm/s^2`` ...); see
        :func:`diagnostics.recordings.read_recording`.
    where : str, optional
        What error messages call ``gear_tables`` (the file they came from).
    settings : DiagnosisSettings, optional
        Thresholds of the pipeline; default its documented settings.

    Returns
    -------
    Diagnosis

    Raises
    ------
    InputError
        An unreadable record (the reader's message), gear tables that are missing
        (``supply="gearset"``) or invalid, or a record that cannot support the analysis.
    """
    options = {"topic": topic, "axis": axis, "sample_rate_hz": sample_rate_hz, "channel": channel,
               "tachometer_channel": tachometer_channel, "units": units}
    segment = _segment_samples(settings)
    pieces = _read_segments(source, max_samples=segment, name=name, **options)
    record = _first(pieces)
    reference = None
    if baseline is not None:
        # A long baseline is read through its first segment: enough to judge the held member
        # at a segment's resolution, in a segment's memory (docs/diagnostics.md, "Long records").
        base_pieces = _read_segments(baseline, max_samples=segment, name=baseline_name,
                                     **options)
        reference = _first(base_pieces)
        close = getattr(base_pieces, "close", None)
        if close is not None:
            close()                     # the rest of a long baseline is not read
    # Loaded after the first pieces are read: a bad file is reported before the pipeline is
    # imported.
    from diagnostics.diagnosis import gear_context
    from diagnostics.segmented import diagnose_segments

    tables = None if gear_tables is None else dict(gear_tables)
    context = gear_context(record, tables, where)
    reference_context = None
    if reference is not None:
        base_tables = tables if baseline_tables is None else dict(baseline_tables)
        base_where = where if baseline_tables is None else None
        reference_context = (gear_context(reference, base_tables, base_where)
                             if base_tables or reference.scenario else context)
    options = {} if settings is None else {"settings": settings}
    stream = _prepend(record, pieces)
    del record                          # held by the stream only, so dropped once diagnosed
    return diagnose_segments(stream, context, reference, reference_context, **options)


def simulate_to_bytes(scenario: Scenario | Mapping[str, Any], format: str, *,
                      duration_s: float | None = None, mesh_forces: bool = False,
                      progress: Callable[[float], None] | None = None) -> bytes:
    """Simulate a scenario and return the recording's file content.

    Parameters
    ----------
    scenario : Scenario or mapping
    format : {"csv", "mcap"}
        CSV (the samples only; the scenario travels in MCAP metadata) or MCAP.
    duration_s : float, optional
        Overrides ``sensor.duration_s``.
    mesh_forces : bool
        Also record the mesh forces.
    progress : callable, optional
        Receives the completed fraction of the integration.

    Raises
    ------
    InputError
        An unknown format, or a scenario :func:`simulator.recording.check_record` refuses.
    """
    fmt = _format_name(format)
    recording = _simulate(as_scenario(scenario), duration_s, mesh_forces, progress, None)
    return _recording_bytes(recording, fmt)


def simulate_to_path(scenario: Scenario | Mapping[str, Any], path: str | os.PathLike[str], *,
                     duration_s: float | None = None, mesh_forces: bool = False,
                     progress: Callable[[float], None] | None = None,
                     name: str | None = None) -> Recording:
    """Simulate a scenario and write the recording atomically; the format from the extension.

    The output path is checked (extension, folder, permission) before anything is simulated, so a
    long simulation is never lost to a typo in the folder name.

    Parameters
    ----------
    scenario : Scenario or mapping
    path : str or path-like
        ``OUT.csv`` (with its ``OUT.json`` side file) or ``OUT.mcap``.
    duration_s, mesh_forces, progress
        As for :func:`simulate_to_bytes`.
    name : str, optional
        The scenario's file name, put in front of error messages about its keys.

    Returns
    -------
    Recording
        What was written.

    Raises
    ------
    InputError
        An output path that cannot be written (:func:`check_output_path`) or a scenario that
        cannot be simulated.
    """
    check_output_path(path)
    recording = _simulate(as_scenario(scenario, name), duration_s, mesh_forces, progress, name)
    from diagnostics.recordings.file_io import write_recording

    write_recording(recording, path)
    return recording


#: Packages a dataset needs beyond the core (the ``dataset`` extra), and what each does there.
DATASET_PACKAGES = {"distributed": "runs the recordings", "pyarrow": "writes manifest.parquet"}


def make_dataset(spec: DatasetSpec | Mapping[str, Any], directory: str | os.PathLike[str], *,
                 scheduler: str | None = None, workers: int | None = None,
                 progress: Callable[[int, int], None] | None = None,
                 name: str | None = None) -> DatasetResult:
    """Make or complete a labelled dataset (contract: "Datasets"; docs/datasets.md).

    Parameters
    ----------
    spec : DatasetSpec or mapping
        A validated spec, or its tables (validated here, before any work starts).
    directory : path
        The dataset folder (created if missing).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running Dask scheduler; default a local cluster.
    workers : int, optional
        Worker processes of the local cluster (default one per core), or the workers to wait
        for on a running one.
    progress : callable, optional
        Called with (recordings finished, recordings in all).
    name : str, optional
        The spec's file name, put in front of error messages about its keys.

    Returns
    -------
    DatasetResult

    Raises
    ------
    InputError
        A bad spec value (its key named), a folder that cannot be written, an unreachable
        scheduler (``supply="scheduler"``) or a worker count below 1 (``supply="workers"``).
    ModuleNotFoundError
        The ``dataset`` extra is not installed (the message says how to install it).
    """
    import importlib.util

    from simulator.dataset.spec import DatasetSpec, dataset_spec_from_dict

    if not isinstance(spec, DatasetSpec):
        spec = dataset_spec_from_dict(dict(spec), name)
    if workers is not None and workers < 1:
        raise InputError(f"{workers} workers: give at least 1", supply="workers")
    for package, does in DATASET_PACKAGES.items():
        if importlib.util.find_spec(package) is None:
            raise ModuleNotFoundError(f"{package} ({does}) is not installed: install the dataset "
                                      "extra, pip install 'sidebands[dataset]'", name=package)
    from simulator.dataset.runner import generate_dataset

    return generate_dataset(spec, directory, scheduler=scheduler, workers=workers,
                            progress=progress)


def check_output_path(path: str | os.PathLike[str]) -> str:
    """The recording format of an output path that can be written, else an :class:`InputError`.

    Returns
    -------
    str
        ``"csv"`` or ``"mcap"``.

    Raises
    ------
    InputError
        An extension other than ``.csv``/``.mcap``, a folder that does not exist or is not
        writable, or a path that is a folder.
    """
    from diagnostics.recordings.sources import format_of_extension

    target = Path(path)
    fmt = format_of_extension(target)
    if fmt is None:
        raise InputError("the output format comes from the extension: use .csv or .mcap",
                         str(path))
    _check_writable(target)
    return fmt


def check_plot_path(path: str | os.PathLike[str]) -> Path:
    """``path`` if the annotated spectrum can be written there, else an :class:`InputError`.

    Checked before a diagnosis, so that its result is not lost to a bad file name: the format
    from the extension (:func:`diagnostics.plot.check_plot_path`) and a folder that is writable.
    """
    from diagnostics.plot import check_plot_path as check_format

    target = check_format(path)
    _check_writable(target)
    return target


def _check_writable(target: Path) -> None:
    folder = target.parent
    if target.is_dir():
        raise InputError("is a folder; give a file name in it", str(target))
    if not folder.is_dir():
        raise InputError(f"the folder {str(folder)!r} does not exist; create it first or write "
                         "elsewhere", str(target))
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"cannot write into the folder {str(folder)!r} (permission denied)",
                         str(target))


def _format_name(format: str) -> str:
    from diagnostics.recordings.sources import EXTENSIONS

    fmt = str(format).lower().removeprefix(".")
    if fmt not in EXTENSIONS.values():
        raise InputError(f"unknown recording format {format!r}; use 'csv' or 'mcap'",
                         supply="format")
    return fmt


def _simulate(scenario: Scenario, duration_s: float | None, mesh_forces: bool,
              progress: Callable[[float], None] | None, name: str | None) -> Recording:
    from simulator.recording import simulate_recording

    try:
        # simulate_recording runs check_record before it integrates anything.
        return simulate_recording(scenario, duration_s=duration_s, mesh_forces=mesh_forces,
                                  progress=progress)
    except InputError as exc:
        # Errors about the scenario's keys name its file; the duration override is not in it.
        raise (in_file(exc, name) if name and exc.supply != "duration" else exc) from None


def _segment_samples(settings: Any) -> int:
    """Samples per piece read: the settings' segment length (the diagnosis's, by default)."""
    if settings is not None:
        return int(settings.max_segment_samples)
    from diagnostics.settings import DEFAULT_SETTINGS

    return DEFAULT_SETTINGS.max_segment_samples


def _read_segments(source: RecordSource, *, max_samples: int, name: str | None,
                   **options: Any) -> Iterator[Recording]:
    from diagnostics.recordings.segments import read_segments

    return read_segments(source, max_samples=max_samples, name=name, **options)


def _first(pieces: Iterator[Recording]) -> Recording:
    """The first piece of a record (every reader yields at least one, or raises)."""
    return next(pieces)


def _prepend(first: Recording, rest: Iterator[Recording]) -> Iterator[Recording]:
    """The pieces again, the first one in front; it is not kept once handed on (memory)."""
    yield first
    del first
    yield from rest


def _recording_bytes(recording: Recording, fmt: str) -> bytes:
    from diagnostics.recordings import recording_to_bytes

    return recording_to_bytes(recording, fmt)
