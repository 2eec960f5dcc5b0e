"""Make a dataset's recordings on ``dask.distributed``: a local cluster, or any running one.

Each recording is one task, :func:`make_recording`, that draws it (:mod:`simulator.dataset.draw`),
simulates it and writes it into the dataset folder; the tasks share nothing but the spec, so they
run in any order on any number of workers. By default a :class:`distributed.LocalCluster` of one
single-threaded worker process per core runs them (``workers`` changes the number); with
``scheduler="tcp://HOST:8786"`` the workers of a cluster started with ``dask scheduler`` and
``dask worker`` do, and the folder must then be one they all see at the same path (a shared file
system).

Writes are atomic: each recording is written under a temporary name beside its destination and
renamed when complete (:func:`diagnostics.recordings.atomic.atomic_files`), then its *done marker*
``.done/NNNNNN.json`` records the drawn scenario's SHA-256 and every file's size and SHA-256. A
recording is skipped when its marker matches the current draw and its files still have that size
and hash, so a second run writes nothing and a run killed mid-way resumes: the recordings it
completed are kept, the one it was writing is made again (its temporary file is removed first).
A recording that cannot be drawn or simulated is reported in the manifest with
``status = "failed"`` and its error, and the others go on.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import logging
import os
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from diagnostics.errors import InputError
from diagnostics.recordings.atomic import atomic_files
from simulator.dataset.draw import draw_recording
from simulator.dataset.manifest import (
    MANIFEST_CSV,
    MANIFEST_PARQUET,
    manifest_row,
    write_if_changed,
    write_manifest,
)
from simulator.dataset.spec import DatasetSpec

DATASET_JSON = "dataset.json"
#: Folder of the done markers, inside the dataset folder.
DONE_DIR = ".done"
#: How long to wait for a scheduler given by address (s).
CONNECT_TIMEOUT_S = 10.0
#: How long to wait for the asked number of workers of a running cluster (s).
WORKERS_TIMEOUT_S = 60.0
#: One thread per worker process: the processes are the parallelism.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "NUMBA_NUM_THREADS": "1"}
#: Temporaries an interrupted atomic write leaves (``.NAME.<16 hex>.tmp``).
_TEMPORARY = re.compile(r"^\..+\.[0-9a-f]{16}\.tmp$")
_HASH_CHUNK = 1 << 20


@dataclasses.dataclass(frozen=True)
class DatasetResult:
    """What :func:`generate_dataset` did.

    Attributes
    ----------
    directory : Path
    rows : list of dict
        The manifest's rows, by index.
    written : int
        Recordings made by this run.
    skipped : int
        Recordings already complete and valid.
    failed : int
        Recordings that could not be made (see their ``error``).
    files_written : list of Path
        The manifest files and ``dataset.json`` this run wrote (empty when they were current).
    """

    directory: Path
    rows: list[dict[str, Any]]
    written: int
    skipped: int
    failed: int
    files_written: list[Path]


def recording_file(spec: DatasetSpec, index: int) -> str:
    """File name of recording ``index``: ``NNNNNN.mcap`` or ``NNNNNN.csv`` (six digits or more)."""
    width = max(6, len(str(spec.dataset.count - 1)))
    return f"{index:0{width}d}.{spec.dataset.format}"


def _files_of(name: str) -> list[str]:
    """The files of a recording: the CSV has its JSON side file."""
    return [name, name.removesuffix(".csv") + ".json"] if name.endswith(".csv") else [name]


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        while chunk := fh.read(_HASH_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def _marker_path(folder: Path, name: str) -> Path:
    return folder / DONE_DIR / (name.rsplit(".", 1)[0] + ".json")


def _complete(folder: Path, name: str, key: str) -> dict[str, Any] | None:
    """The done marker of a recording whose files are complete and match ``key``, else None."""
    try:
        marker = json.loads(_marker_path(folder, name).read_text())
        if marker.get("key") != key:
            return None
        for file, info in marker["files"].items():
            path = folder / file
            if path.stat().st_size != info["bytes"] or _sha256(path) != info["sha256"]:
                return None
        return marker
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def make_recording(index: int, spec: DatasetSpec, directory: str) -> dict[str, Any]:
    """Draw, simulate and write one recording unless it is already complete (a worker's task).

    Parameters
    ----------
    index : int
    spec : DatasetSpec
    directory : str
        The dataset folder, as the worker sees it.

    Returns
    -------
    dict
        Its manifest row, plus ``_written`` (whether this call wrote the recording). Never
        raises for a recording that fails: the row says ``status = "failed"`` and why.
    """
    folder = Path(directory)
    draw = draw_recording(spec, index)
    name = recording_file(spec, index)
    row = manifest_row(draw, name)
    row["_written"] = False
    if draw.error is not None or draw.scenario is None:
        return row
    done = _complete(folder, name, draw.key)
    if done is None:
        try:
            from diagnostics.recordings.file_io import write_recording
            from simulator.recording import simulate_recording

            write_recording(simulate_recording(draw.scenario), folder / name)
            files = {f: {"bytes": (folder / f).stat().st_size, "sha256": _sha256(folder / f)}
                     for f in _files_of(name)}
            done = {"key": draw.key, "files": files}
            marker = _marker_path(folder, name)
            marker.parent.mkdir(exist_ok=True)
            with atomic_files(marker) as (fh,):
                fh.write(json.dumps(done, indent=1).encode())
            row["_written"] = True
        except Exception as exc:  # noqa: BLE001 - a failed recording is reported, the rest go on
            row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
            return row
    info = done["files"][name]
    row.update(bytes=info["bytes"], sha256=info["sha256"])
    return row


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: of a new local cluster, or of the scheduler at an address.

    Parameters
    ----------
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running scheduler; default a :class:`distributed.LocalCluster`.
    workers : int, optional
        Local cluster: its worker processes (default one per core). Running cluster: wait until
        it has at least this many workers.

    Raises
    ------
    InputError
        No scheduler answers at the address, or too few workers join it in time
        (``supply="scheduler"``).
    """
    from distributed import Client, LocalCluster

    if workers is not None and workers < 1:
        raise InputError(f"{workers} workers: give at least 1", supply="workers")
    if scheduler is None:
        n = workers or os.cpu_count() or 1
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=None, silence_logs=logging.ERROR,
                          env=WORKER_ENV) as cluster, Client(cluster) as client:
            yield client
        return
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"no Dask scheduler answered within {CONNECT_TIMEOUT_S:g} s ({exc}); "
                         "start one with `dask scheduler` and workers with `dask worker "
                         "tcp://HOST:8786`, or leave the address out for a local cluster",
                         scheduler, supply="scheduler") from None
    try:
        if workers:
            try:
                client.wait_for_workers(workers, timeout=WORKERS_TIMEOUT_S)
            except TimeoutError:
                raise InputError(f"fewer than {workers} workers joined the scheduler within "
                                 f"{WORKERS_TIMEOUT_S:g} s; start them with `dask worker "
                                 f"{scheduler}`", scheduler, supply="scheduler") from None
        yield client
    finally:
        client.close()


def generate_dataset(spec: DatasetSpec, directory: str | os.PathLike[str], *,
                     scheduler: str | None = None, workers: int | None = None,
                     client: Any = None,
                     progress: Callable[[int, int], None] | None = None) -> DatasetResult:
    """Make (or complete) a dataset: its recordings, ``manifest.csv``/``.parquet``, ``dataset.json``.

    Parameters
    ----------
    spec : DatasetSpec
        From :func:`~simulator.dataset.spec.load_dataset_spec`.
    directory : path
        The dataset folder (created if missing). On a running cluster, a path every worker sees.
    scheduler, workers
        As for :func:`dask_client`.
    client : distributed.Client, optional
        Use this client (a notebook's) instead of making one; ``scheduler`` and ``workers`` are
        then ignored.
    progress : callable, optional
        Called with (recordings finished, recordings in all) as they finish.

    Returns
    -------
    DatasetResult

    Raises
    ------
    InputError
        A folder that cannot be created or written, or a scheduler that cannot be reached.
    """
    folder = Path(directory)
    _prepare(folder)
    count = spec.dataset.count
    if client is not None:
        rows = _run(client, spec, folder, progress)
    else:
        with dask_client(scheduler, workers) as own:
            rows = _run(own, spec, folder, progress)
    written = sum(r.pop("_written") for r in rows)
    failed = sum(r["status"] == "failed" for r in rows)
    files = write_manifest(folder, rows)
    summary = {
        "spec": spec.to_json_dict(), "seed": spec.dataset.seed, "version": package_version(),
        "format": spec.dataset.format,
        "counts": {"recordings": count, "ok": count - failed, "failed": failed,
                   "healthy": sum(r["fault_member"] == "healthy" for r in rows),
                   "faulty": sum(r["fault_member"] not in (None, "healthy") for r in rows)},
        "manifest": [MANIFEST_CSV, MANIFEST_PARQUET],
    }
    if write_if_changed(folder / DATASET_JSON, (json.dumps(summary, indent=2) + "\n").encode()):
        files.append(folder / DATASET_JSON)
    return DatasetResult(folder, rows, written, count - written - failed, failed, files)


def _prepare(folder: Path) -> None:
    """Create the folder and remove the temporaries an interrupted run left."""
    if folder.exists() and not folder.is_dir():
        raise InputError("is a file; give a folder for the dataset", str(folder))
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / DONE_DIR).mkdir(exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the dataset folder ({exc.strerror})", str(folder)) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError("cannot write into the dataset folder (permission denied)", str(folder))
    for sub in (folder, folder / DONE_DIR):
        for path in sub.iterdir():
            if _TEMPORARY.match(path.name):
                path.unlink(missing_ok=True)


def _run(client: Any, spec: DatasetSpec, folder: Path,
         progress: Callable[[int, int], None] | None) -> list[dict[str, Any]]:
    from distributed import as_completed

    count = spec.dataset.count
    futures = client.map(make_recording, range(count), spec=spec, directory=str(folder.resolve()),
                         pure=False)
    index_of = {future.key: i for i, future in enumerate(futures)}
    rows = []
    for done, future in enumerate(as_completed(futures), start=1):
        index = index_of[future.key]
        try:
            row = future.result()
        except Exception as exc:  # noqa: BLE001 - a worker died on it: reported, the rest go on
            row = manifest_row(draw_recording(spec, index), recording_file(spec, index))
            row.update(status="failed", error=f"{type(exc).__name__}: {exc}", _written=False)
        rows.append(row)
        future.release()
        if progress is not None:
            progress(done, count)
    return sorted(rows, key=lambda r: r["index"])


def package_version() -> str:
    """The installed sidebands version (``0+unknown`` when run from a bare source tree)."""
    from importlib import metadata

    try:
        return metadata.version("sidebands")
    except metadata.PackageNotFoundError:
        return "0+unknown"
