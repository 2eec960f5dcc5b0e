"""MATLAB ``.mat`` recordings: v5 (through :func:`scipy.io.loadmat`) and v7.3 (HDF5, ``h5py``).

A MAT file holds named variables; every real numeric vector of at least 2 samples (an
``N x 1`` or ``1 x N`` matrix) is a candidate channel, so scalars such as the speed variable
``X105RPM`` of the CWRU bearing data never are. A scalar named like a sample rate
(:data:`RATE_NAMES`, Hz) gives the rate; otherwise ``sample_rate_hz`` must be given. Only the
variables used are loaded (:func:`scipy.io.whosmat` lists them from the headers).

v7.3 files are HDF5 files (after a 512-byte MATLAB header): each variable is a dataset under the
root with a ``MATLAB_class`` attribute; MATLAB stores arrays column-major, so an ``N x 1``
column appears to HDF5 as shape ``(1, N)``.
"""

from __future__ import annotations

import contextlib
import struct
import zlib
from collections.abc import Iterator
from typing import Any

import numpy as np

from diagnostics.errors import RecordingError
from diagnostics.recordings._channels import (
    ReadOptions,
    agree_rate,
    as_file,
    build,
    build_pieces,
    choose,
    library_error,
    quoted,
)
from diagnostics.recordings._limits import (
    check_count,
    decoded_bound,
    inflated_size,
    source_size,
    too_large,
)
from diagnostics.recordings._pieces import sliced
from diagnostics.recordings.recording import Recording
from diagnostics.recordings.sources import Source, describe, head_of, is_path
from diagnostics.settings import DEFAULT_SETTINGS

#: The start of a MAT v5 file's 116-byte text header (MATLAB, "MAT-File Format", 2021).
MAT5_TEXT = b"MATLAB 5.0 MAT-file"
#: The start of a v7.3 file's header text (the HDF5 data follow at offset 512).
MAT73_TEXT = b"MATLAB 7.3 MAT-file"
#: The HDF5 signature (HDF5 File Format Specification, "Format Signature").
HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
#: Scalar variables taken as the sample rate, Hz (lower case; the usual acquisition spellings).
RATE_NAMES = ("fs", "sample_rate_hz", "sample_rate", "samplerate", "sampling_rate",
              "sampling_frequency")
_NUMERIC = ("double", "single", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32",
            "uint64")


def read_mat(source: Source, *, name: str | None = None,
             options: ReadOptions | None = None) -> Recording:
    """Read a recording from a MATLAB v5 or v7.3 ``.mat`` file.

    Parameters
    ----------
    source : path, bytes or binary file object
    name : str, optional
        What messages call a source that is not a path.
    options : ReadOptions, optional
        ``channel`` is a variable name or 0-based index among the candidates (file order);
        ``sample_rate_hz`` is required unless the file has a rate scalar (:data:`RATE_NAMES`).

    Raises
    ------
    RecordingError
        A truncated or corrupt file, no or several candidates without a choice (listed), an
        unknown variable, NaN or infinite samples (the variable and index), no sample rate.
    """
    options = options or ReadOptions()
    where = describe(source, name)
    label = None if is_path(source) else where
    fh = as_file(source, where)
    head = head_of(fh, where)
    if head.startswith(MAT73_TEXT) or head.startswith(HDF5_MAGIC):
        return _read_v73(fh, where, label, options)
    if not head.startswith(MAT5_TEXT[:6]):
        raise RecordingError(f"not a MATLAB file: it starts with neither {MAT5_TEXT.decode()!r} "
                             f"(v5) nor the HDF5 signature (v7.3) but {quoted(head[:20])}", where)
    return _read_v5(fh, where, label, options)


def _read_v5(fh: Any, where: str, label: str | None, options: ReadOptions) -> Recording:
    import scipy.io

    _check_v5_inflation(fh, where)
    try:
        listed = scipy.io.whosmat(fh)
        if hasattr(fh, "seek"):
            fh.seek(0)
    except Exception as exc:  # noqa: BLE001 - scipy raises many types on a corrupt file
        raise library_error(exc, where, "MATLAB v5") from None
    vectors = {n: int(np.prod(shape)) for n, shape, cls in listed
               if cls in _NUMERIC and len(shape) == 2 and min(shape) == 1 and max(shape) >= 2}
    rates = [n for n, shape, cls in listed
             if cls in _NUMERIC and int(np.prod(shape)) == 1 and n.lower() in RATE_NAMES]
    chosen = _chosen_names(vectors, options, where)
    try:
        data = scipy.io.loadmat(fh, variable_names=chosen + rates[:1])
    except Exception as exc:  # noqa: BLE001
        raise library_error(exc, where, "MATLAB v5") from None
    rate = _stored_rate(data, rates, options, where)
    channels = {n: (data[n] if n in data else np.empty(size)) for n, size in vectors.items()}
    return build(where, "mat", rate, channels, options, what="variable", label=label)


def _read_v73(fh: Any, where: str, label: str | None, options: ReadOptions) -> Recording:
    import h5py

    try:
        with h5py.File(fh, "r") as f:
            vectors, rates = _v73_variables(f, where, source_size(fh))
            chosen = _chosen_names(vectors, options, where)
            _check_chunks(f, chosen, where)
            data = {n: np.asarray(f[n][()]) for n in chosen + rates[:1]}
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001 - h5py raises OSError, KeyError, ValueError ...
        raise library_error(exc, where, "MATLAB v7.3 (HDF5)") from None
    rate = _stored_rate(data, rates, options, where)
    channels = {n: (data[n] if n in data else np.empty(size)) for n, size in vectors.items()}
    return build(where, "mat", rate, channels, options, what="variable", label=label)


def _check_v5_inflation(fh: Any, where: str) -> None:
    """Refuse a v5 file whose compressed elements inflate to more than the bound, before
    scipy inflates any of them (:mod:`diagnostics.recordings._limits`).

    scipy inflates a ``miCOMPRESSED`` element whole when it loads the variable, whatever its
    size: a 1 MB file can hold 1 GB of zeros. The top-level elements are walked by their tags
    (MATLAB "MAT-File Format": 128-byte header, then ``(type, bytes)`` tags in the header's
    byte order) and each compressed one is inflated in blocks, counting, until all of them
    together pass :func:`~diagnostics.recordings._limits.decoded_bound` of the file's size.
    """
    size = source_size(fh)
    bound = decoded_bound(size)
    with _binary(fh) as stream:
        stream.seek(0)
        header = stream.read(128)
        order = "<" if header[126:128] == b"IM" else ">"
        pos, total = 128, 0
        while pos + 8 <= size:
            stream.seek(pos)
            mdtype, nbytes = struct.unpack(order + "II", stream.read(8))
            if mdtype >> 16:  # the small data element format: 4 bytes of data in the tag
                pos += 8
                continue
            if mdtype == _MI_COMPRESSED:
                try:
                    total += inflated_size("zlib", stream.read(nbytes), bound - total)
                except zlib.error:
                    return  # damaged: scipy's own message names it
                if total > bound:
                    raise too_large(f"the compressed variables up to byte {pos + 8 + nbytes}",
                                    f"more than {bound}", bound, size, where)
                pos += 8 + nbytes
            else:
                pos += 8 + nbytes + (-nbytes % 8)  # other elements are padded to 8 bytes


#: MATLAB v5 data type of a zlib-compressed element ("MAT-File Format", table 1-1).
_MI_COMPRESSED = 15


@contextlib.contextmanager
def _binary(fh: Any) -> Iterator[Any]:
    """A path opened for reading, or the file object itself (its position restored)."""
    if is_path(fh):
        with open(fh, "rb") as stream:
            yield stream
        return
    here = fh.tell()
    try:
        yield fh
    finally:
        fh.seek(here)


def _v73_variables(f: Any, where: str, file_size: int) -> tuple[dict[str, int], list[str]]:
    """The candidate vectors (name -> length) and rate scalars of an open v7.3 file.

    Raises
    ------
    RecordingError
        More than ``max_file_objects`` items at the root, or a numeric dataset that declares
        more bytes than the file may decode to (HDF5 returns fill values for chunks never
        written: an 8 MB file can declare 1e10 samples).
    """
    import h5py

    check_count(len(f), DEFAULT_SETTINGS.max_file_objects, "variables", where)
    bound = decoded_bound(file_size)
    vectors: dict[str, int] = {}
    rates: list[str] = []
    for key, item in f.items():
        cls = item.attrs.get("MATLAB_class", b"")
        cls = cls.decode() if isinstance(cls, bytes) else str(cls)
        if not isinstance(item, h5py.Dataset) or cls not in _NUMERIC:
            continue
        shape = item.shape
        declared = int(np.prod(shape, dtype=object)) * item.dtype.itemsize
        if declared > bound:
            raise too_large(f"variable {quoted(key)} (shape {shape})", declared, bound,
                            file_size, where)
        if len(shape) == 2 and min(shape) == 1 and max(shape) >= 2:
            vectors[key] = int(np.prod(shape))
        elif int(np.prod(shape)) == 1 and key.lower() in RATE_NAMES:
            rates.append(key)
    return vectors, rates


def iter_mat_segments(source: Source, max_samples: int, *, name: str | None = None,
                      options: ReadOptions | None = None,
                      length_only: bool = False) -> Iterator[Recording | tuple[int, float]]:
    """Consecutive pieces of a MATLAB recording (:func:`read_mat`'s checks and messages).

    A v7.3 file given by path is read a piece at a time (``h5py`` dataset slices: HDF5 reads
    only the chunks a slice touches). A v5 file is read whole by :func:`scipy.io.loadmat`,
    which cannot read part of a variable, and then cut: its memory bound is the file's size,
    or for compressed variables the decoded bound (:mod:`diagnostics.recordings._limits`).
    Bytes and file objects are read whole too. With ``length_only`` the one item (v7.3
    path) is (samples, rate) of the chosen variables, from the file's metadata.
    """
    options = options or ReadOptions()
    where = describe(source, name)
    head = head_of(source, where)
    if not is_path(source) or not (head.startswith(MAT73_TEXT) or head.startswith(HDF5_MAGIC)):
        yield from sliced(read_mat(source, name=name, options=options), max_samples)
        return
    import h5py

    try:
        f = h5py.File(source, "r")
    except Exception as exc:  # noqa: BLE001 - as in _read_v73
        raise library_error(exc, where, "MATLAB v7.3 (HDF5)") from None
    with f:
        try:
            vectors, rates = _v73_variables(f, where, source_size(source))
            _check_chunks(f, _chosen_names(vectors, options, where), where)  # as read_mat
            data = {n: np.asarray(f[n][()]) for n in rates[:1]}
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise library_error(exc, where, "MATLAB v7.3 (HDF5)") from None
        rate = _stored_rate(data, rates, options, where)

        def load(variable: str, first: int, stop: int) -> np.ndarray:
            dataset = f[variable]
            try:
                if dataset.shape[0] == 1:
                    return np.asarray(dataset[0, first:stop])
                return np.asarray(dataset[first:stop, 0])
            except Exception as exc:  # noqa: BLE001
                raise library_error(exc, where, "MATLAB v7.3 (HDF5)") from None

        yield from build_pieces(where, "mat", rate, vectors, load, options, max_samples,
                                what="variable", length_only=length_only)


def _check_chunks(f: Any, names: list[str], where: str) -> None:
    """Refuse a deflate-compressed chunk of the chosen datasets that inflates to more than its
    chunk's size, before HDF5 inflates it (its deflate filter grows its buffer until the
    stream ends). Each stored chunk is read raw and inflated in blocks, counting."""
    for name in names:
        dataset = f[name]
        if dataset.chunks is None or dataset.compression != "gzip":
            continue
        chunk_bytes = int(np.prod(dataset.chunks)) * dataset.dtype.itemsize
        for i in range(dataset.id.get_num_chunks()):
            info = dataset.id.get_chunk_info(i)
            if info.filter_mask:
                continue  # a filter was skipped for this chunk: stored as it is
            _, raw = dataset.id.read_direct_chunk(info.chunk_offset)
            try:
                real = inflated_size("zlib", raw, chunk_bytes)
            except zlib.error:
                return  # damaged: HDF5's own message names it
            if real > chunk_bytes:
                raise RecordingError(f"variable {quoted(name)}: the chunk at {info.chunk_offset} "
                                     f"inflates to more than its {chunk_bytes} bytes; the file "
                                     "is corrupt or a decompression bomb", where)


def _chosen_names(vectors: dict[str, int], options: ReadOptions, where: str) -> list[str]:
    """The variables to load: the chosen acceleration and tachometer (validated by ``build``
    later against the same candidates; here only to load no more than needed)."""
    names = [choose(vectors, options.channel, "channel", "variable", where),
             choose(vectors, options.tachometer_channel, "tachometer_channel", "variable", where)]
    return [n for n in names if n is not None]


def _stored_rate(data: dict[str, Any], rates: list[str], options: ReadOptions,
                 where: str) -> float | None:
    if not rates:
        return None
    value = float(np.asarray(data[rates[0]]).reshape(-1)[0])
    if not (np.isfinite(value) and value > 0):
        raise RecordingError(f"variable {quoted(rates[0])} (the sample rate) is {value!r}; it "
                             "must be a positive number of Hz", where, supply="sample_rate_hz")
    return agree_rate(value, options, where, f"variable {quoted(rates[0])}")
