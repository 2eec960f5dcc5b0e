"""Every numba text kernel of the recording formats: decimal numbers, CSV rows, MCAP messages.

The formats store samples as decimal text (the contract's CSV, and the JSON messages of its MCAP
channels), and Python's own ``repr``/``float``/``json`` handle a few MB/s of numbers: far too
slow for 3 million samples a minute. These kernels print and parse that text over blocks of
bytes, with no Python loop per number.

All of them live in this one module because numba's on-disk cache (``cache=True``) keys a
compiled function on its own source file only: a kernel in another file that called these would
keep running stale cached machine code after an edit here.

Printing (:func:`format_numbers`), per column:

* :data:`MODE_FIXED`: fixed point with ``decimals`` decimals, ``m = rint(x * 10**decimals)``
  (the ``time_s`` column). The product is one float64 multiplication, so when ``x * 10**d`` lies
  within float64 rounding of a half unit the last digit may differ by one from a correctly
  rounded ``f"{x:.{d}f}"``: the printed value is within half a unit of the last decimal plus
  half an ulp of ``x * 10**d``.
* :data:`MODE_G9`: 9 significant digits (the CSV's other columns), trailing zeros dropped;
  integers below 1e9 as integers (exact). As above, the 9-digit rounding is that of Python's
  ``f"{x:.8e}"`` except within float64 rounding of a tie, where it may be the other neighbour:
  relative error at most 5e-9 (half a unit in the 9th digit) plus 2**-52.
* :data:`MODE_F32`: float32 precision (the MCAP samples): ``f = float32(x)`` is printed with 8
  significant digits when its nearest 8-digit decimal ``m * 10**k`` reads back as ``f`` (parsed
  exactly and cast to float32), else with 9, which always read back. The read-back is checked on
  the exact fast path below: ``-22 <= k <= 22``, or ``k > 22`` with ``m * 10**(k - 22) <=
  2**53``, i.e. about 1e-15 <= |f| <= 9.007e37; outside it 9 digits are printed. Integers below
  1e9 are printed as integers (exact, up to 9 digits), and trailing zeros are dropped in every
  case. A correct parser therefore returns a float64 that casts to ``f`` exactly. The result is
  not always the shortest such decimal (``float32(0.3)`` prints as ``0.30000001``, numpy's
  shortest repr is ``0.3``), but when the shortest needs 9 digits it is that one.

Notation: ``-`` for negative numbers and, in every mode, ``-0.0`` for negative zero (JSON's
``-0`` is the integer 0); in the significant-digit modes fixed point when the leading digit's
power is within [-4, 8], ``d.ddde-5`` / ``d.ddde20`` otherwise, with no ``+`` and no leading
zeros in exponents. The values must be finite (the callers check).

Parsing (:func:`scan_numbers`): JSON numbers (optional ``-``, digits without a leading zero,
optional fraction and exponent) with at most 18 significant digits whose value ``m * 10**k`` is
exactly rounded by one IEEE operation (Clinger's fast path [1]_) are converted here, bit for bit
as Python's ``float()`` converts them; anything else is reported (:data:`PARSE_BAD`,
:data:`PARSE_SLOW`) for the caller to hand to ``float``/``json``, so no value is ever
approximated and no infinity or NaN is produced here.

References
----------
.. [1] W. D. Clinger, "How to read floating point numbers accurately", PLDI 1990, 92-101 (the
   fast path: an integer mantissa below 2**53 times or divided by an exact power of ten <= 1e22
   is correctly rounded by one IEEE multiplication or division).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# ---------------------------------------------------------------------------------------------
# Numbers
#
# Only the two loop kernels, format_numbers and scan_numbers, take arrays. numba reference-counts
# every array passed to a jitted function, even an inlined one, and an atomic increment per
# number costs more than printing it: the per-number helpers therefore work on scalars only.
# ---------------------------------------------------------------------------------------------

# Kernel options: cached on disk, GIL released (the MCAP format runs them in worker threads),
# and numpy's error model: no Python ZeroDivisionError checks around the integer divisions by
# constants in the digit loops (25 % of the printing time); no kernel divides by a variable.
_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}

#: Exact powers of ten 1e0 .. 1e22 (the largest exactly representable in float64).
POW10 = np.array([float(f"1e{k}") for k in range(23)])
_SCALE_MIN = -330
#: Correctly rounded 10**k for k in [-330, 309] (index k + 330), to scale a value to its digits.
SCALE10 = np.array([float(f"1e{k}") for k in range(_SCALE_MIN, 310)])
#: 10**k as int64, k = 0..18.
INT10 = np.array([10**k for k in range(19)], dtype=np.int64)
# "00", "01", ..., "99": two digits per table lookup halve the divisions when printing.
_PAIRS = np.frombuffer(b"".join(b"%02d" % i for i in range(100)), dtype=np.uint8).copy()

#: Modes of format_numbers, per column.
MODE_FIXED = 0  # fixed point with `decimals` decimals (time_s)
MODE_G9 = 1  # 9 significant digits (CSV values)
MODE_F32 = 2  # float32 precision: 8 significant digits if they read back as the float32, else 9

#: Status of scan_numbers.
PARSE_OK = 0  # every number parsed exactly; stopped at a terminator, or after `limit` numbers
PARSE_BAD = 1  # the bytes at the returned index are not a number followed by a delimiter
PARSE_SLOW = 2  # a valid number there, outside the exact fast path: ask an exact slow parser

TWO53 = 9007199254740992


@njit(**_JIT, inline="always")
def n_digits(m: int) -> int:
    """Number of decimal digits of ``m`` (0 <= m < 10**18; 0 has one)."""
    n = 1
    while n < 18 and m >= INT10[n]:
        n += 1
    return n


@njit(**_JIT, inline="always")
def decimal_exponent(x: float) -> int:
    """floor(log10(x)) for finite x > 0, from the binary exponent (no log10 call)."""
    e2 = math.frexp(x)[1] - 1
    e10 = (e2 * 78913) >> 18  # floor(e2 * log10(2)) for |e2| < 2**11
    if x >= SCALE10[e10 + 1 - _SCALE_MIN]:
        e10 += 1
    return e10


@njit(**_JIT, inline="always")
def scaled_rint(x: float, k: int) -> int:
    """rint(x * 10**k) for x > 0 (in two steps when 10**k itself would overflow)."""
    if k > 300:
        x = x * 1e100
        k -= 100
    return np.int64(np.rint(x * SCALE10[k - _SCALE_MIN]))


@njit(**_JIT, inline="always")
def round_digits(x: float, e10: int, p: int) -> tuple[int, int]:
    """(m, k): x > 0 rounded to ``p`` significant digits, ``x ~ m * 10**k``, 10**(p-1) <= m."""
    k = e10 - p + 1
    m = scaled_rint(x, -k)
    if m >= INT10[p]:  # 9.99...95 rounded up to 10.0...0, or e10 one too low
        k += 1
        m = scaled_rint(x, -k)
    elif m < INT10[p - 1]:  # e10 one too high (only next to a power of ten)
        k -= 1
        m = scaled_rint(x, -k)
    return m, k


@njit(**_JIT, inline="always")
def exact_value(m: int, k: int) -> float:
    """``m * 10**k`` correctly rounded (Clinger [1]_), or NaN outside the fast path.

    Exact when m <= 2**53 and |k| <= 22 (one IEEE multiplication or division of two exact
    operands), or when k > 22 but m * 10**(k - 22) is still an exact integer.
    """
    if m > TWO53:
        return np.nan
    if m == 0:
        return 0.0
    if 0 <= k <= 22:
        return np.float64(m) * POW10[k]
    if -22 <= k < 0:
        return np.float64(m) / POW10[-k]
    if 22 < k <= 37 and m <= TWO53 // INT10[k - 22]:
        return np.float64(m * INT10[k - 22]) * POW10[22]
    return np.nan


@njit(**_JIT, inline="always")
def f32_digits(x: float, f: np.float32) -> tuple[int, int, int]:
    """(m, k, n): 8 significant digits of x = float64(f) > 0 if they read back as ``f``, else 9.

    The read-back is what a correct JSON reader returns (:func:`exact_value`) cast to float32.
    """
    e10 = decimal_exponent(x)
    m, k = round_digits(x, e10, 8)
    back = exact_value(m, k)
    if back == back and np.float32(back) == f:
        return m, k, 8
    m, k = round_digits(x, e10, 9)
    return m, k, 9


@njit(**_JIT)
def format_numbers(values: np.ndarray, modes: np.ndarray, decimals: int, out: np.ndarray,
                   pos: int, col_sep: int, row_end: int) -> int:
    """Print the finite ``values[r, c]`` row by row into ``out[pos:]``; returns the new end.

    Columns are printed per ``modes[c]`` (:data:`MODE_FIXED`, :data:`MODE_G9`,
    :data:`MODE_F32`) and separated by the byte ``col_sep``; each row is followed by the byte
    ``row_end`` unless it is negative. In :data:`MODE_F32` each value is first rounded to
    float32 (finite values only: the caller checks the range). Numbers need at most 16 bytes
    plus the separator, fixed point at most 20 + ``decimals``. Notation: integers as digits;
    fixed point when the leading digit's power is within [-4, 8] (``0.00012``, ``12.5``);
    ``d.ddde-5`` / ``d.ddde20`` otherwise, which JSON and CSV readers all accept.
    """
    rows, cols = values.shape
    for r in range(rows):
        for c in range(cols):
            if c:
                out[pos] = col_sep
                pos += 1
            mode = modes[c]
            x = np.float64(values[r, c])
            if mode == MODE_F32:
                x = np.float64(np.float32(x))
            if x == 0 and math.copysign(1.0, x) < 0:  # "-0.0": JSON's "-0" is the integer 0
                out[pos] = 45
                out[pos + 1] = 48
                out[pos + 2] = 46
                out[pos + 3] = 48
                pos += 4
                continue
            if x < 0:
                out[pos] = 45
                pos += 1
                x = -x
            # Choose digits m (n of them) and a layout: 0 digits then `zeros` zeros, 1 digits with
            # `frac` of them after the point, 2 scientific with exponent e10.
            layout = 0
            zeros = 0
            frac = 0
            e10 = 0
            if mode == MODE_FIXED:
                m = np.int64(np.rint(x * SCALE10[decimals - _SCALE_MIN]))
                n = n_digits(m)
                if decimals > 0:
                    layout = 1
                    frac = decimals
            elif x == 0.0 or (x < 1e9 and x == math.floor(x)):
                m = np.int64(x)
                n = n_digits(m)
            else:
                if mode == MODE_F32:
                    m, k, n = f32_digits(x, np.float32(x))
                else:
                    m, k = round_digits(x, decimal_exponent(x), 9)
                    n = 9
                while m % 10 == 0:
                    m //= 10
                    k += 1
                    n -= 1
                e10 = k + n - 1
                if -4 <= e10 <= 8:
                    if k >= 0:
                        zeros = k
                    else:
                        layout = 1
                        frac = -k
                else:
                    layout = 2
            # Where the digits go: after "0.000" for values below 1, one byte right where a
            # point or the scientific point is inserted after them.
            if layout == 1 and n <= frac:
                out[pos] = 48
                out[pos + 1] = 46
                pos += 2
                for _ in range(frac - n):
                    out[pos] = 48
                    pos += 1
                first = pos
                layout = 0
            elif layout != 0:
                first = pos + 1
            else:
                first = pos
            p = first + n
            d = m
            while d >= 100:
                q = d // 100
                t = 2 * (d - q * 100)
                out[p - 1] = _PAIRS[t + 1]
                out[p - 2] = _PAIRS[t]
                p -= 2
                d = q
            if d >= 10:
                out[p - 1] = _PAIRS[2 * d + 1]
                out[p - 2] = _PAIRS[2 * d]
            else:
                out[p - 1] = 48 + d
            if layout == 0:
                pos = first + n
                for _ in range(zeros):
                    out[pos] = 48
                    pos += 1
            elif layout == 1:
                for q in range(n - frac):
                    out[pos + q] = out[pos + q + 1]
                out[pos + n - frac] = 46
                pos = first + n
            else:
                out[pos] = out[pos + 1]
                if n > 1:
                    out[pos + 1] = 46
                    pos = first + n
                else:
                    pos += 1
                out[pos] = 101
                pos += 1
                if e10 < 0:
                    out[pos] = 45
                    pos += 1
                    e10 = -e10
                if e10 >= 100:
                    out[pos] = 48 + e10 // 100
                    pos += 1
                    e10 %= 100
                    out[pos] = _PAIRS[2 * e10]
                    pos += 1
                elif e10 >= 10:
                    out[pos] = _PAIRS[2 * e10]
                    pos += 1
                out[pos] = 48 + e10 % 10
                pos += 1
        if row_end >= 0:
            out[pos] = row_end
            pos += 1
    return pos


@njit(**_JIT)
def scan_numbers(buf: np.ndarray, i: int, out: np.ndarray, at: int, stride: int, limit: int,
                 stop: int, json_blanks: bool) -> tuple[int, int, int]:
    """Parse up to ``limit`` comma-separated JSON numbers from ``buf[i:]`` into
    ``out[at + j * stride]``: returns (count, index, status).

    Blanks (space, tab; with ``json_blanks`` also CR and LF) may surround numbers and commas.
    A number must be followed by a comma, the byte ``stop`` (or CR when ``stop`` is LF), or the
    end of ``buf``. The scan ends after ``limit`` numbers (at the byte that follows them) or at
    a terminator (status :data:`PARSE_OK`), or at the start of a cell it cannot take exactly:
    :data:`PARSE_BAD` (not a JSON number) or :data:`PARSE_SLOW` (a number with more than 18
    significant digits or outside Clinger's fast path [1]_).
    """
    end = buf.size
    count = 0
    while count < limit:
        while i < end and (buf[i] == 32 or buf[i] == 9
                           or (json_blanks and (buf[i] == 10 or buf[i] == 13))):
            i += 1
        start = i
        neg = i < end and buf[i] == 45
        if neg:
            i += 1
        m = 0
        digits = i
        while i < end:
            d = np.int64(buf[i]) - 48
            if d < 0 or d > 9:
                break
            m = m * 10 + d
            i += 1
        nd = i - digits
        if nd == 0 or (nd > 1 and buf[digits] == 48):
            return count, start, PARSE_BAD
        k = 0
        if i < end and buf[i] == 46:
            i += 1
            point = i
            while i < end:
                d = np.int64(buf[i]) - 48
                if d < 0 or d > 9:
                    break
                m = m * 10 + d
                i += 1
            if i == point:
                return count, start, PARSE_BAD
            k = point - i
            nd += i - point
        if i < end and (buf[i] == 101 or buf[i] == 69):
            i += 1
            sign = 1
            if i < end and (buf[i] == 45 or buf[i] == 43):
                sign = 44 - np.int64(buf[i])  # '+' 43 -> 1, '-' 45 -> -1
                i += 1
            first = i
            e = 0
            while i < end:
                d = np.int64(buf[i]) - 48
                if d < 0 or d > 9:
                    break
                if e < 100000:
                    e = e * 10 + d
                i += 1
            if i == first:
                return count, start, PARSE_BAD
            k += sign * e
        after = i
        while after < end and (buf[after] == 32 or buf[after] == 9
                               or (json_blanks and (buf[after] == 10 or buf[after] == 13))):
            after += 1
        if after < end and buf[after] != 44 and buf[after] != stop \
                and not (stop == 10 and buf[after] == 13):
            return count, start, PARSE_BAD
        v = exact_value(m, k) if nd <= 18 else np.nan
        if v != v:
            return count, start, PARSE_SLOW
        out[at + count * stride] = -v if neg else v
        count += 1
        i = after
        if i >= end or buf[i] != 44:
            break
        if count < limit:
            i += 1
    return count, i, PARSE_OK


# ---------------------------------------------------------------------------------------------
# CSV rows
# ---------------------------------------------------------------------------------------------

#: Status of parse_rows.
ROWS_OK = 0  # all rows parsed
ROWS_FEW = 1  # a line ended before the last column
ROWS_MANY = 2  # a line has more cells than the header
ROWS_TRUNCATED = 3  # the file ended inside a line, before its last column
ROWS_BLANK = 4  # an empty line with data after it
ROWS_BAD_END = 5  # a lone carriage return inside a line
ROWS_SLOW_FULL = 6  # the list of cells for Python is full: resolve them and call again


@njit(**_JIT)
def count_lines(buf: np.ndarray, start: int) -> int:
    n = 0
    for i in range(start, buf.size):
        if buf[i] == 10:
            n += 1
    return n


@njit(**_JIT)
def parse_rows(buf: np.ndarray, pos: int, row: int, ncols: int, out: np.ndarray,
                slow: np.ndarray) -> tuple[int, int, int, int, int]:
    """Parse data rows from ``buf[pos:]``; cell (row, c) goes to ``out[c * nrows + row]``.

    ``out`` is the flat (column-major) view of a (ncols, nrows) array. Cells outside the exact
    fast path are listed in ``slow`` as (row, column, start, end) for Python to convert.
    Returns ``(status, pos, row, cells, n_slow)``: where it stopped and, for a structural error,
    the row and the number of cells that line had.
    """
    end = buf.size
    nrows = out.size // ncols
    n_slow = 0
    room = slow.shape[0] - ncols
    while pos < end:
        if buf[pos] == 10 or buf[pos] == 13:
            j = pos
            while j < end and (buf[j] == 10 or buf[j] == 13 or buf[j] == 32 or buf[j] == 9):
                j += 1
            if j == end:  # trailing blank lines are harmless
                return ROWS_OK, end, row, 0, n_slow
            return ROWS_BLANK, pos, row, 0, n_slow
        c = 0
        while True:
            count, pos, status = scan_numbers(buf, pos, out, c * nrows + row, nrows, ncols - c,
                                              10, False)
            c += count
            if status != PARSE_OK:  # hand the cell to Python, then go on after it
                slow[n_slow, 0] = row
                slow[n_slow, 1] = c
                slow[n_slow, 2] = pos
                while pos < end and buf[pos] != 44 and buf[pos] != 10:
                    pos += 1
                slow[n_slow, 3] = pos
                n_slow += 1
                c += 1
            if pos < end and buf[pos] == 44:
                if c >= ncols:
                    return ROWS_MANY, pos, row, c, n_slow
                pos += 1
                continue
            if pos < end and buf[pos] == 13:
                pos += 1
            if pos < end and buf[pos] != 10:
                return ROWS_BAD_END, pos, row, c, n_slow
            if c < ncols:
                return (ROWS_TRUNCATED if pos >= end else ROWS_FEW), pos, row, c, n_slow
            pos += 1
            break
        row += 1
        if n_slow > room:
            return ROWS_SLOW_FULL, pos, row, 0, n_slow
    return ROWS_OK, pos, row, 0, n_slow


# ---------------------------------------------------------------------------------------------
# MCAP sample-batch messages (JSON)
# ---------------------------------------------------------------------------------------------

def _bytes(text: str) -> np.ndarray:
    """UTF-8 bytes of ``text`` as a uint8 array (a constant inside kernels)."""
    return np.frombuffer(text.encode(), dtype=np.uint8).copy()


_HEAD_SEC = _bytes('{"timestamp":{"sec":')
_HEAD_NSEC = _bytes(',"nsec":')
_HEAD_RATE = _bytes('},"sample_rate_hz":')
_HEAD_SAMPLES = _bytes(',"samples":[')
_KEY_TIMESTAMP = _bytes("timestamp")
_KEY_RATE = _bytes("sample_rate_hz")
_KEY_SAMPLES = _bytes("samples")
_KEY_SEC = _bytes("sec")
_KEY_NSEC = _bytes("nsec")


@njit(**_JIT)
def _put_bytes(out: np.ndarray, pos: int, text: np.ndarray) -> int:
    for j in range(text.size):
        out[pos + j] = text[j]
    return pos + text.size


@njit(**_JIT)
def _put_int(out: np.ndarray, pos: int, v: int) -> int:
    """Write the integer ``v >= 0`` in decimal."""
    n = n_digits(v)
    for q in range(n - 1, -1, -1):
        out[pos + q] = 48 + v % 10
        v //= 10
    return pos + n


@njit(**_JIT)
def format_batch_messages(values: np.ndarray, starts: np.ndarray, sec: np.ndarray, nsec: np.ndarray,
                     rate_text: np.ndarray, out: np.ndarray, offsets: np.ndarray,
                     lengths: np.ndarray) -> None:
    """Write message b (samples ``values[starts[b]:starts[b+1]]``) at ``out[offsets[b]:]``.

    The samples are printed as a column of float32 numbers, each followed by a comma; the last
    comma then becomes the closing bracket.
    """
    modes = np.full(1, MODE_F32, dtype=np.int64)
    for b in range(starts.size - 1):
        pos = _put_bytes(out, offsets[b], _HEAD_SEC)
        pos = _put_int(out, pos, sec[b])
        pos = _put_bytes(out, pos, _HEAD_NSEC)
        pos = _put_int(out, pos, nsec[b])
        pos = _put_bytes(out, pos, _HEAD_RATE)
        pos = _put_bytes(out, pos, rate_text)
        pos = _put_bytes(out, pos, _HEAD_SAMPLES)
        n = starts[b + 1] - starts[b]
        if n:
            column = values[starts[b]:starts[b + 1]].reshape((n, 1))
            pos = format_numbers(column, modes, 0, out, pos, 44, 44) - 1
        out[pos] = 93
        out[pos + 1] = 125
        lengths[b] = pos + 2 - offsets[b]


@njit(**_JIT)
def _skip_ws(buf: np.ndarray, i: int) -> int:
    while i < buf.size and (buf[i] == 32 or buf[i] == 10 or buf[i] == 13 or buf[i] == 9):
        i += 1
    return i


@njit(**_JIT)
def _key(buf: np.ndarray, i: int) -> tuple[int, int]:
    """Key at ``buf[i]`` (a quote): (key id, index after the colon); id -1 if not a plain key.

    Ids: 0 timestamp, 1 sample_rate_hz, 2 samples, 3 sec, 4 nsec, 5 any other key.
    """
    if i >= buf.size or buf[i] != 34:
        return -1, i
    start = i + 1
    j = start
    while j < buf.size and buf[j] != 34:
        if buf[j] == 92:  # an escape: leave the message to json.loads
            return -1, j
        j += 1
    if j >= buf.size:
        return -1, j
    kid = 5
    n = j - start
    for cand, text in enumerate((_KEY_TIMESTAMP, _KEY_RATE, _KEY_SAMPLES, _KEY_SEC, _KEY_NSEC)):
        if n == text.size:
            same = True
            for q in range(n):
                if buf[start + q] != text[q]:
                    same = False
                    break
            if same:
                kid = cand
    j = _skip_ws(buf, j + 1)
    if j >= buf.size or buf[j] != 58:
        return -1, j
    return kid, _skip_ws(buf, j + 1)


@njit(**_JIT)
def _parse_value(buf: np.ndarray, i: int, scratch: np.ndarray) -> tuple[bool, float, int]:
    """One number (followed by ``,`` or ``}``) at ``buf[i]``: (ok, value, index after it)."""
    count, i, status = scan_numbers(buf, i, scratch, 0, 1, 1, 125, True)
    return status == PARSE_OK and count == 1, scratch[0], i


@njit(**_JIT)
def _parse_time(buf: np.ndarray, i: int, scratch: np.ndarray) -> tuple[bool, int, int, int]:
    """``{"sec": S, "nsec": N}`` at ``buf[i]``: (ok, sec, nsec, index after it)."""
    if i >= buf.size or buf[i] != 123:
        return False, 0, 0, i
    sec = -1
    nsec = -1
    i = _skip_ws(buf, i + 1)
    while True:
        kid, i = _key(buf, i)
        if kid != 3 and kid != 4:
            return False, 0, 0, i
        ok, v, i = _parse_value(buf, i, scratch)
        if not ok or v < 0 or v != math.floor(v) or v >= 2.0**53:
            return False, 0, 0, i
        if kid == 3:
            sec = np.int64(v)
        else:
            nsec = np.int64(v)
        if i < buf.size and buf[i] == 44:
            i = _skip_ws(buf, i + 1)
            continue
        if i < buf.size and buf[i] == 125:
            return sec >= 0 and 0 <= nsec < 1000000000, sec, nsec, i + 1
        return False, 0, 0, i


@njit(**_JIT)
def _parse_samples(buf: np.ndarray, i: int, out: np.ndarray, at: int) -> tuple[int, int]:
    """JSON array of numbers at ``buf[i]`` into ``out[at:]``: (count or -1, index after it)."""
    if i >= buf.size or buf[i] != 91:
        return -1, i
    i = _skip_ws(buf, i + 1)
    if i < buf.size and buf[i] == 93:
        return 0, i + 1
    count, i, status = scan_numbers(buf, i, out, at, 1, out.size - at, 93, True)
    if status != PARSE_OK or i >= buf.size or buf[i] != 93:
        return -1, i
    return count, i + 1


@njit(**_JIT)
def parse_batch_message(buf: np.ndarray, out: np.ndarray,
                   at: int) -> tuple[bool, int, int, float, int]:
    """Parse one sample-batch message into ``out[at:]``: (ok, sec, nsec, rate, count).

    ``ok`` is False for anything but a JSON object with exactly the keys timestamp,
    sample_rate_hz and samples, plain numbers on the fast path; the caller then uses json.
    """
    fail = (False, 0, 0, 0.0, 0)
    scratch = np.empty(1)
    i = _skip_ws(buf, 0)
    if i >= buf.size or buf[i] != 123:
        return fail
    i = _skip_ws(buf, i + 1)
    seen = 0
    sec = 0
    nsec = 0
    rate = 0.0
    count = 0
    while True:
        kid, i = _key(buf, i)
        if kid == 0:
            ok, sec, nsec, i = _parse_time(buf, i, scratch)
        elif kid == 1:
            ok, rate, i = _parse_value(buf, i, scratch)
        elif kid == 2:
            count, i = _parse_samples(buf, i, out, at)
            ok = count >= 0
        else:
            ok = False
        if not ok or seen & (1 << kid):
            return fail
        seen |= 1 << kid
        i = _skip_ws(buf, i)
        if i < buf.size and buf[i] == 44:
            i = _skip_ws(buf, i + 1)
            continue
        if i < buf.size and buf[i] == 125 and _skip_ws(buf, i + 1) == buf.size and seen == 7:
            return True, sec, nsec, rate, count
        return fail


@njit(**_JIT)
def count_rows(buf: np.ndarray, line_end: int, content: bool, line_len: int,
               limit: int) -> tuple[int, int, bool, int, int]:
    """Survey the lines of one block of a CSV file (read block by block, state carried over).

    Parameters
    ----------
    buf : numpy.ndarray of uint8
        The next bytes of the file.
    line_end : int
        The byte that ends a line (LF, or CR for classic Mac OS files).
    content, line_len : bool, int
        State after the previous block: whether the unfinished line holds a byte other than
        blanks (space, tab, CR, LF), and its length so far, bytes.
    limit : int
        Longest line accepted, bytes.

    Returns
    -------
    rows, lines, content, line_len, over : int, int, bool, int, int
        Line ends of lines with content (data rows), all line ends, the state after the block,
        and the index in ``buf`` at which a line grew longer than ``limit`` (-1 if none; the
        survey stops there).

    Notes
    -----
    Once a line has content the rest of it is skipped by a search for its end alone, so the
    cost is one comparison per byte (the blanks test runs only at the start of lines).
    """
    rows = 0
    lines = 0
    n = buf.size
    i = 0
    while i < n:
        if not content:
            b = buf[i]
            if b == line_end:
                lines += 1
                line_len = 0
                i += 1
                continue
            if b != 32 and b != 9 and b != 13 and b != 10:
                content = True
            line_len += 1
            if line_len > limit:
                return rows, lines, content, line_len, i
            i += 1
            continue
        start = i
        while i < n and buf[i] != line_end:
            i += 1
        before = line_len
        line_len += i - start
        if line_len > limit:  # its (limit + 1)-th byte is at start + limit - before
            return rows, lines, content, limit + 1, start + limit - before
        if i < n:
            rows += 1
            lines += 1
            content = False
            line_len = 0
            i += 1
    return rows, lines, content, line_len, -1
