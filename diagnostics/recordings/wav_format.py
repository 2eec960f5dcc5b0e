"""WAV recordings through :func:`scipy.io.wavfile.read`: integer PCM and IEEE float.

The rate is the file's. Integer PCM is scaled to [-1, 1) (divided by 2**(bits-1); 8-bit WAV is
unsigned, offset by 128), float samples are taken as they are; ``units`` then scales the result
to m/s^2 (a recorder's full scale is the user's to give, e.g. through ``units="g"`` for a
+/-1 g full scale). Channels are numbered 0, 1, ... in the file's interleaving order.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator

import numpy as np

from diagnostics.errors import RecordingError
from diagnostics.recordings._channels import (
    ReadOptions,
    agree_rate,
    as_file,
    build,
    build_pieces,
    library_error,
    quoted,
)
from diagnostics.recordings._pieces import sliced
from diagnostics.recordings.recording import Recording
from diagnostics.recordings.sources import Source, describe, head_of, is_path


def is_wav(head: bytes) -> bool:
    """Whether ``head`` starts like a WAV file: ``RIFF``, a size, ``WAVE`` (RIFF/RIFX/RF64)."""
    return head[:4] in (b"RIFF", b"RIFX", b"RF64") and head[8:12] == b"WAVE"


def read_wav(source: Source, *, name: str | None = None,
             options: ReadOptions | None = None) -> Recording:
    """Read a recording from a WAV file.

    Parameters
    ----------
    source : path, bytes or binary file object
    name : str, optional
        What messages call a source that is not a path.
    options : ReadOptions, optional
        ``channel`` is a 0-based channel index (required for a multi-channel file).

    Raises
    ------
    RecordingError
        Not WAV, truncated or corrupt, several channels without a choice, NaN or infinite float
        samples, a ``sample_rate_hz`` that differs from the file's.
    """
    from scipy.io import wavfile

    options = options or ReadOptions()
    where = describe(source, name)
    label = None if is_path(source) else where
    fh = as_file(source, where)
    _check_magic(head_of(fh, where), where)
    try:
        with warnings.catch_warnings():
            # A file cut short is refused below by its length, not left to a warning.
            warnings.simplefilter("error", wavfile.WavFileWarning)
            rate, data = wavfile.read(fh)
    except Exception as exc:  # noqa: BLE001 - scipy raises ValueError, EOFError, warnings ...
        raise library_error(exc, where, "WAV") from None
    columns = _scaled(np.asarray(data))
    channels = {str(i): columns[:, i] for i in range(columns.shape[1])}
    rate = agree_rate(float(rate), options, where, "header")
    return build(where, "wav", rate, channels, options, what="channel", label=label)


def _scaled(data: np.ndarray) -> np.ndarray:
    """Frames (frame, channel) as float64: integer PCM scaled to [-1, 1), floats as they are."""
    if data.dtype.kind == "u":
        half = 2.0 ** (8 * data.dtype.itemsize - 1)
        samples = (data.astype(np.float64) - half) / half
    elif data.dtype.kind == "i":
        samples = data.astype(np.float64) / 2.0 ** (8 * data.dtype.itemsize - 1)
    else:
        samples = data.astype(np.float64)
    return samples.reshape(samples.shape[0], -1)


def iter_wav_segments(source: Source, max_samples: int, *, name: str | None = None,
                      options: ReadOptions | None = None,
                      length_only: bool = False) -> Iterator[Recording | tuple[int, float]]:
    """Consecutive pieces of a WAV recording (:func:`read_wav`'s checks and messages).

    A path is mapped by :func:`scipy.io.wavfile.read` (``mmap=True``), which finds the data
    chunk and its layout without reading it; each piece's frames are then read from the file
    at their offset (``numpy.fromfile``), so memory holds one piece, not the file's pages.
    Bytes, file objects and layouts scipy cannot map (24-bit PCM) are read whole and cut.
    With ``length_only`` the one item is (samples, rate) of the chosen channels, from the
    header alone (for a path scipy can map).
    """
    from scipy.io import wavfile

    options = options or ReadOptions()
    where = describe(source, name)
    if not is_path(source):
        yield from sliced(read_wav(source, name=name, options=options), max_samples)
        return
    _check_magic(head_of(source, where), where)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", wavfile.WavFileWarning)
            rate, mapped = wavfile.read(source, mmap=True)
        offset, dtype, shape = int(mapped.offset), mapped.dtype, mapped.shape
        del mapped  # closes the map
    except ValueError as exc:
        if "mmap" not in str(exc):
            raise library_error(exc, where, "WAV") from None
        yield from sliced(read_wav(source, name=name, options=options), max_samples)
        return
    except Exception as exc:  # noqa: BLE001 - as in read_wav
        raise library_error(exc, where, "WAV") from None
    n_frames = shape[0]
    n_channels = 1 if len(shape) == 1 else shape[1]
    rate = agree_rate(float(rate), options, where, "header")
    frames: dict[tuple[int, int], np.ndarray] = {}

    def load(channel: str, first: int, stop: int) -> np.ndarray:
        if (first, stop) not in frames:
            frames.clear()  # the acceleration's and tachometer's frames are the same read
            raw = np.fromfile(source, dtype=dtype, count=(stop - first) * n_channels,
                              offset=offset + first * n_channels * dtype.itemsize)
            frames[first, stop] = _scaled(raw.reshape(stop - first, n_channels))
        return frames[first, stop][:, int(channel)]

    sizes = {str(i): n_frames for i in range(n_channels)}
    yield from build_pieces(where, "wav", rate, sizes, load, options, max_samples,
                            what="channel", length_only=length_only)


def _check_magic(head: bytes, where: str) -> None:
    """Refuse a file that does not start as a RIFF WAVE file does."""
    if not is_wav(head):
        raise RecordingError(f"not a WAV file: it starts with {quoted(head[:12])}, not "
                             "RIFF....WAVE", where)
