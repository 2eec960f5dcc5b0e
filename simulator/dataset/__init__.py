"""Labelled synthetic datasets: a spec of draws, one reproducible recording per index, on Dask.

Public names (also exported by :mod:`simulator`)::

    from simulator import generate_dataset, load_dataset_spec

    spec = load_dataset_spec("examples/dataset.toml")
    result = generate_dataset(spec, "out/dataset")        # a LocalCluster, one worker per core
    print(result.written, result.skipped, result.failed)

Modules, one idea each: :mod:`~simulator.dataset.spec` (the validated spec),
:mod:`~simulator.dataset.draw` (one recording from the spec, the seed and its index),
:mod:`~simulator.dataset.manifest` (the manifest's rows and files),
:mod:`~simulator.dataset.runner` (the recordings on ``dask.distributed``, atomic and resumable).
See docs/datasets.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from diagnostics.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from simulator.dataset.draw import DrawnRecording, draw_recording
    from simulator.dataset.manifest import read_manifest
    from simulator.dataset.runner import DatasetResult, dask_client, generate_dataset
    from simulator.dataset.spec import (
        DatasetOptions,
        DatasetSpec,
        dataset_spec_from_dict,
        load_dataset_spec,
    )

#: Public name -> the module that defines it.
_SOURCES = {
    "DatasetOptions": "simulator.dataset.spec",
    "DatasetSpec": "simulator.dataset.spec",
    "dataset_spec_from_dict": "simulator.dataset.spec",
    "load_dataset_spec": "simulator.dataset.spec",
    "DrawnRecording": "simulator.dataset.draw",
    "draw_recording": "simulator.dataset.draw",
    "read_manifest": "simulator.dataset.manifest",
    "DatasetResult": "simulator.dataset.runner",
    "dask_client": "simulator.dataset.runner",
    "generate_dataset": "simulator.dataset.runner",
}

__all__ = [
    "DatasetOptions",
    "DatasetResult",
    "DatasetSpec",
    "DrawnRecording",
    "dask_client",
    "dataset_spec_from_dict",
    "draw_recording",
    "generate_dataset",
    "load_dataset_spec",
    "read_manifest",
]

__getattr__, __dir__ = lazy_exports(__name__, _SOURCES)
