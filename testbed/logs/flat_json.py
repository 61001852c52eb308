"""Compact JSON encoders of the run log's flat messages, in Python (issue 15, item 3).

The log's JSON channels (testbed/logs/run_log.py ``SCHEMAS``) carry flat records: a time and
a handful of numbers (states, thrust, tracking errors, estimates), a solver record (numbers,
an integer, a string and two flags) and the horizon of a plan (a few arrays of numbers). The
generic path turns each message into plain Python with a recursive walk (``_jsonable``) and
then ``json.dumps``; these encoders write the same records straight from their fields with a
precompiled template per key set. The run log renders most records with compiled code
(testbed/logs/fast_json.py); these are its Python counterparts for what that leaves
(records with a subnormal number) and the parts it does not render (the end of a solver
record, :func:`solver_tail`, which the run log keeps per distinct value).

The bytes are *identical* to the generic path's ``json.dumps(_jsonable(msg),
separators=(",", ":"))`` (floats by ``float.__repr__``, non-finite numbers as ``null``,
strings escaped to ASCII as ``json.dumps`` does), so readers, schemas, Foxglove layouts and
reruns see no difference; ``tests/test_log_encoding.py`` compares both paths on random and
edge-case values. A value outside the fast path's types (an unexpected field type) is
reported by returning None, and the caller uses the generic path.
"""

from __future__ import annotations

import json
import math
from json.encoder import encode_basestring_ascii as _json_str

import numpy as _np

_FREPR = float.__repr__
_ISFINITE = math.isfinite


def num(x) -> str:
    """One float as JSON: ``float.__repr__`` of a finite value, ``null`` otherwise."""
    x = float(x)
    return _FREPR(x) if _ISFINITE(x) else "null"


def scalar(v) -> str | None:
    """A number or None as JSON as the generic path writes it (floats and numpy floats by
    :func:`num`, Python and numpy integers as integers, None as null); None for any other type."""
    if v is None:
        return "null"
    if isinstance(v, float):            # float and numpy.float64
        return num(v)
    tv = type(v)
    if tv is int:
        return int.__repr__(v)
    if isinstance(v, _np.floating):
        return num(v)
    if isinstance(v, _np.integer):
        return int.__repr__(int(v))
    return None


_TAILS: dict[tuple[str, ...], str] = {}


def _tail_template(keys: tuple[str, ...]) -> str:
    tpl = _TAILS.get(keys)
    if tpl is None:
        tpl = _TAILS[keys] = "".join(f',"{k}":%s' for k in keys) + "}"
    return tpl


def head(t: float) -> str:
    """The opening of a flat record, ``{"t":<t>`` (a :func:`tail` closes it)."""
    return '{"t":' + num(t)


def tail(keys: tuple[str, ...], values: list) -> str:
    """The rest of a flat record after its :func:`head`: ``,"k0":v0,...}`` of Python floats
    (e.g. from ``ndarray.tolist()``; non-finite -> null)."""
    tpl = _tail_template(keys)
    if _ISFINITE(sum(values)):           # no inf or nan among them (an overflow takes the slow way)
        return tpl % tuple(values)       # %s of a float is float.__repr__
    return tpl % tuple(_FREPR(v) if _ISFINITE(v) else "null" for v in values)


_THRUST_KEYS: dict[int, tuple[str, ...]] = {}


def thrust_keys(n: int) -> tuple[str, ...]:
    """("u1", ..., "un")."""
    k = _THRUST_KEYS.get(n)
    if k is None:
        k = _THRUST_KEYS[n] = tuple(f"u{i + 1}" for i in range(n))
    return k


def _array(values) -> str:
    return "[" + ",".join(num(v) for v in values) + "]"


_XYPSI = ("x", "y", "psi")
_XY = ("x", "y")
_COMPACT = json.JSONEncoder(separators=(",", ":"), allow_nan=True).encode


def plan(t: float, ref, pred, glob) -> bytes:
    """The plan record (testbed.Reference) of float arrays ref (N, 3), pred (M, 2), glob
    (K, 3) or None."""
    parts = [(_XYPSI, ref.T.tolist()), (_XY, pred.T.tolist())]
    if glob is not None:
        parts.append((_XYPSI, glob.T.tolist()))
    t = float(t)
    if _ISFINITE(t + sum(sum(c) for _, cs in parts for c in cs)):
        # all finite (an overflow takes the slow way): json's C encoder, floats by float.__repr__
        cols = [dict(zip(names, cs)) for names, cs in parts]
        return _COMPACT({"t": t, "reference": cols[0], "predicted": cols[1],
                         "global_reference": cols[2] if glob is not None else None}).encode("ascii")
    cols = ["{" + ",".join(f'"{n}":' + _array(c) for n, c in zip(names, cs)) + "}" for names, cs in parts]
    return ('{"t":%s,"reference":%s,"predicted":%s,"global_reference":%s}'
            % (num(t), cols[0], cols[1], cols[2] if glob is not None else "null")).encode("ascii")


def solver_tail(iterations, status: str | None, fallback: bool, failed: bool) -> bytes | None:
    """The end of a solver record (testbed.SolverDiagnostics) after its solve time,
    ``,"iterations":..,"status":..,"fallback":..,"failed":..}``, when the fields have the usual
    types (an integer or None, a str or None, two bools); else None."""
    if type(fallback) is not bool or type(failed) is not bool or not (status is None or type(status) is str):
        return None
    it_s = None if type(iterations) is bool else scalar(iterations)
    if it_s is None:
        return None
    return (',"iterations":%s,"status":%s,"fallback":%s,"failed":%s}' % (
        it_s, "null" if status is None else _json_str(status), "true" if fallback else "false",
        "true" if failed else "false")).encode("ascii")
