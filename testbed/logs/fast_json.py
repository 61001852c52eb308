"""JSON records of float arrays rendered by compiled code (issue 15, item 3).

The run log's busiest JSON records (testbed/logs/run_log.py: /<vessel>/state, /thrust and
/thrust_applied at the log rate; /<vessel>/reference, /estimate, /error and the time and
solve time of /solver/<component> per control instant) are numbers only.
Written by Python, each number costs a ``float.__repr__`` (David Gay's dtoa, ~0.4 us) and
each record a handful of string operations. Here a record is a :class:`Template` (literal
text around runs of numbers) and :func:`render` writes many records of one template at
once, in numba-compiled code: numbers by the Schubfach algorithm (R. Giulietti, "The
Schubfach way to render doubles", 2020; the algorithm of Java's ``Double.toString`` since
JDK 19), which gives the shortest decimal that reads back as the same double, the nearest
one if there are several, i.e. the digits of ``float.__repr__``, then laid out as
``float.__repr__`` does (fixed notation for decimal exponents -4 < decpt <= 16, ``.0`` for
integers, else ``1.5e-07`` / ``1e+16``); non-finite numbers as ``null``.

The bytes are *identical* to testbed/logs/flat_json.py's (and the generic
``json.dumps``'s): ``tests/test_log_encoding.py`` compares every number's text with
``float.__repr__`` on 300 000 random bit patterns and on the edge cases (powers of two and
ten, the notation boundaries, integers, the largest and smallest normal numbers), and whole
records with the generic path (4.5 million random doubles agreed when this was written).
Subnormal numbers (below 2.2e-308, where Java's rules for the shortest decimal differ from
Python's) are left to Python: :func:`render` returns None and the caller takes flat_json.
The compiled functions are cached by numba beside this file (the first import compiles them,
a few seconds once).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["Template", "render", "warm_up"]

_K_MIN, _K_MAX = -324, 292          # decimal exponents of the table below (doubles)


def _g_table() -> tuple[np.ndarray, np.ndarray]:
    """Schubfach's g = floor(beta) + 1 for 10^-k = beta 2^r, 2^125 <= beta < 2^126, split into
    its upper and lower 63 bits (g1, g0), for k = _K_MIN.._K_MAX; exact integer arithmetic."""
    g1 = np.empty(_K_MAX - _K_MIN + 1, np.uint64)
    g0 = np.empty_like(g1)
    for k in range(_K_MIN, _K_MAX + 1):
        num, den = (10 ** -k, 1) if k <= 0 else (1, 10 ** k)
        r = num.bit_length() - den.bit_length() - 126
        while True:
            b = num // (den << r) if r >= 0 else (num << -r) // den       # floor(10^-k / 2^r)
            if b >= 1 << 126:
                r += 1
            elif b < 1 << 125:
                r -= 1
            else:
                break
        g = b + 1
        g1[k - _K_MIN], g0[k - _K_MIN] = g >> 63, g & ((1 << 63) - 1)
    return g1, g0


_G1, _G0 = _g_table()
_U1, _U2, _U10, _U32, _U52, _U63 = (np.uint64(n) for n in (1, 2, 10, 32, 52, 63))
_M32 = np.uint64(0xFFFF_FFFF)
_M52 = np.uint64((1 << 52) - 1)
_M63 = np.uint64((1 << 63) - 1)
_C_MIN = np.uint64(1 << 52)
_TEN_INV = np.uint64(115_292_150_460_684_698 << 4)     # ceil(2^64 / 10): mulhi(s, _TEN_INV) = s // 10
_Q_MIN = -1074


@numba.njit(inline="always", cache=True)
def _mulhi(a, b):
    """The upper 64 bits of the 128-bit product of two uint64."""
    a0, a1, b0, b1 = a & _M32, a >> _U32, b & _M32, b >> _U32
    p0, p1, p2 = a0 * b0, a0 * b1, a1 * b0
    mid = (p0 >> _U32) + (p1 & _M32) + (p2 & _M32)
    return a1 * b1 + (p1 >> _U32) + (p2 >> _U32) + (mid >> _U32)


@numba.njit(inline="always", cache=True)
def _rop(g1, g0, cp):
    """Schubfach's round-to-odd product of g (g1 2^63 + g0) and cp."""
    x1 = _mulhi(g0, cp)
    y0 = g1 * cp
    y1 = _mulhi(g1, cp)
    z = (y0 >> _U1) + x1
    return (y1 + (z >> _U63)) | (((z & _M63) + _M63) >> _U63)


@numba.njit(cache=True)
def _shortest(q, c):
    """The shortest decimal f 10^e (the nearest one among the shortest, ties to even) that
    reads back as the normal double c 2^q."""
    out = c & _U1
    cb = c << _U2
    cbr = cb + _U2
    if c != _C_MIN or q == _Q_MIN:
        cbl = cb - _U2
        k = (q * 661_971_961_083) >> 41                      # floor(q log10(2))
    else:
        cbl = cb - _U1
        k = (q * 661_971_961_083 - 274_743_187_321) >> 41    # floor(log10(3/4 2^q))
    h = np.uint64(q + ((-k * 913_124_641_741) >> 38) + 2)   # q + floor(-k log2(10)) + 2
    g1, g0 = _G1[k - _K_MIN], _G0[k - _K_MIN]
    vb = _rop(g1, g0, cb << h)
    vbl = _rop(g1, g0, cbl << h)
    vbr = _rop(g1, g0, cbr << h)
    s = vb >> _U2
    if s >= np.uint64(100):
        sp10 = _U10 * _mulhi(s, _TEN_INV)
        tp10 = sp10 + _U10
        upin = vbl + out <= sp10 << _U2
        wpin = (tp10 << _U2) + out <= vbr
        if upin != wpin:
            return (sp10 if upin else tp10), k
    t = s + _U1
    uin = vbl + out <= s << _U2
    win = (t << _U2) + out <= vbr
    if uin != win:
        return (s if uin else t), k
    mid = (s + t) << _U1
    if vb < mid or (vb == mid and (s & _U1) == np.uint64(0)):
        return s, k
    return t, k


@numba.njit(cache=True)
def _put(out, pos, text):
    for ch in text:
        out[pos] = ch
        pos += 1
    return pos


_NULL = np.frombuffer(b"null", np.uint8)
_ZERO = np.frombuffer(b"0.0", np.uint8)


@numba.njit(cache=True)
def _number(bits, out, pos, digits):
    """Write the double of ``bits`` as ``float.__repr__`` does (``null`` if not finite) at
    out[pos:]; the new position, or -1 for a subnormal number."""
    bq = np.int64((bits >> _U52) & np.uint64(0x7FF))
    if bq == 0x7FF:
        return _put(out, pos, _NULL)
    if bits >> _U63:
        out[pos] = 45                                        # "-"
        pos += 1
    t = bits & _M52
    if bq == 0:
        if t == np.uint64(0):
            return _put(out, pos, _ZERO)
        return -1
    mq = 1075 - bq                                           # the double is c 2^-mq
    c = _C_MIN | t
    f, e = np.uint64(0), 0
    if 0 < mq < 53 and (c >> np.uint64(mq)) << np.uint64(mq) == c:
        f = c >> np.uint64(mq)                               # an integer
    else:
        f, e = _shortest(-mq, c)
    while f % _U10 == np.uint64(0):
        f //= _U10
        e += 1
    n = 0
    while f:
        digits[n] = 48 + np.int64(f % _U10)
        f //= _U10
        n += 1
    decpt = n + e                                            # the value is 0.d1d2... 10^decpt
    if decpt <= -4 or decpt > 16:
        out[pos] = digits[n - 1]
        pos += 1
        if n > 1:
            out[pos] = 46                                    # "."
            pos += 1
            for i in range(n - 2, -1, -1):
                out[pos] = digits[i]
                pos += 1
        x = decpt - 1
        out[pos] = 101                                       # "e"
        out[pos + 1] = 45 if x < 0 else 43
        pos += 2
        x = abs(x)
        if x >= 100:
            out[pos] = 48 + x // 100
            pos += 1
        out[pos] = 48 + x // 10 % 10
        out[pos + 1] = 48 + x % 10
        return pos + 2
    if decpt <= 0:
        out[pos] = 48
        out[pos + 1] = 46
        pos += 2
        for _ in range(-decpt):
            out[pos] = 48
            pos += 1
        for i in range(n - 1, -1, -1):
            out[pos] = digits[i]
            pos += 1
        return pos
    for i in range(n - 1, -1, -1):
        if n - 1 - i == decpt:
            out[pos] = 46
            pos += 1
        out[pos] = digits[i]
        pos += 1
    if decpt >= n:
        for _ in range(decpt - n):
            out[pos] = 48
            pos += 1
        out[pos] = 46
        out[pos + 1] = 48
        pos += 2
    return pos


# at most 24 characters per number ("-2.2250738585072014e-308") and its comma
_NUMBER_MAX = 25


@numba.njit(cache=True)
def _render(text, text_ends, counts, bits, rows):
    """``rows`` records of one template: text[prev end:text_ends[s]] then counts[s] numbers
    (comma-separated) per segment s, the numbers from bits (row after row). Returns the
    bytes and where each record ends; no records if a number is subnormal."""
    width = bits.size // rows if rows else 0
    out = np.empty(rows * (text.size + _NUMBER_MAX * width), np.uint8)
    ends = np.empty(rows, np.int64)
    digits = np.empty(20, np.uint8)
    pos = 0
    j = 0
    for i in range(rows):
        start = 0
        for s in range(text_ends.size):
            for k in range(start, text_ends[s]):
                out[pos] = text[k]
                pos += 1
            start = text_ends[s]
            for m in range(counts[s]):
                if m:
                    out[pos] = 44                            # ","
                    pos += 1
                pos = _number(bits[j], out, pos, digits)
                if pos < 0:
                    return out[:0], ends[:0]
                j += 1
        ends[i] = pos
    return out[:pos], ends


class Template:
    """A JSON record: ``parts`` alternate literal text and how many numbers follow it, e.g.
    ``['{"t":', 1, ',"x":[', 3, ']}']`` for ``{"t":<n>,"x":[<n>,<n>,<n>]}``."""

    def __init__(self, parts) -> None:
        text, ends, counts = b"", [], []
        for p in parts:
            if isinstance(p, str):
                if len(ends) > len(counts):
                    counts.append(0)
                text += p.encode("ascii")
                ends.append(len(text))
            else:
                counts.append(int(p))
        if len(ends) > len(counts):
            counts.append(0)
        self.text = np.frombuffer(text, np.uint8)
        self.text_ends = np.array(ends, np.int64)
        self.counts = np.array(counts, np.int64)
        #: numbers per record
        self.width = int(sum(counts))


def render(template: Template, values: np.ndarray) -> list[bytes] | None:
    """The records of ``template`` filled with the rows of ``values`` (rows, width), one
    ``bytes`` each; None if a value is subnormal (the caller writes those records itself)."""
    v = np.ascontiguousarray(values, dtype=np.float64).reshape(-1, template.width)
    data, ends = _render(template.text, template.text_ends, template.counts, v.reshape(-1).view(np.uint64),
                         len(v))
    if len(ends) < len(v):
        return None
    raw = data.tobytes()
    stops = ends.tolist()
    return [raw[a:b] for a, b in zip([0] + stops[:-1], stops)]


def warm_up() -> None:
    """Load (or compile, the first time; numba caches it beside this file) the renderer, so
    that a run does not pay for it at its first record."""
    render(Template(['{"t":', 1, "}"]), np.zeros((1, 1)))


_TEMPLATES: dict[tuple, Template] = {}


def records(keys: tuple[str, ...], t, values: np.ndarray) -> list[bytes] | None:
    """Flat records ``{"t": t, keys[0]: row[0], ...}``, one per row of ``values`` (rows,
    len(keys)), ``t`` one time or one per row; None if a value is subnormal."""
    tpl = _TEMPLATES.get(keys)
    if tpl is None:
        tpl = _TEMPLATES[keys] = Template(['{"t":', 1, *(p for k in keys for p in (f',"{k}":', 1)), "}"])
    rows = np.empty((len(values), len(keys) + 1))
    rows[:, 0] = t
    rows[:, 1:] = values
    return render(tpl, rows)


def plans(t: np.ndarray, ref: np.ndarray, pred: np.ndarray, glob: np.ndarray | None) -> list[bytes] | None:
    """Plan records (testbed.Reference), as testbed/logs/flat_json.py ``plan``, of P plans of
    one shape: times t (P,), float arrays ref (P, N, 3), pred (P, M, 2), glob (P, K, 3) or
    None; None if a value is subnormal."""
    key = (ref.shape[1], pred.shape[1], None if glob is None else glob.shape[1])
    tpl = _TEMPLATES.get(key)
    if tpl is None:
        n, m, k = key
        parts = ['{"t":', 1, ',"reference":{"x":[', n, '],"y":[', n, '],"psi":[', n,
                 ']},"predicted":{"x":[', m, '],"y":[', m, ']},"global_reference":']
        parts += ["null}"] if k is None else ['{"x":[', k, '],"y":[', k, '],"psi":[', k, "]}}"]
        tpl = _TEMPLATES[key] = Template(parts)
    cols = [np.reshape(t, (-1, 1)), ref.transpose(0, 2, 1).reshape(len(ref), -1),
            pred.transpose(0, 2, 1).reshape(len(pred), -1)]
    if glob is not None:
        cols.append(glob.transpose(0, 2, 1).reshape(len(glob), -1))
    return render(tpl, np.hstack(cols))
