"""Small helpers shared by the guidance modules (settings coercion, angle interpolation)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def coerce_float(obj: Any, name: str, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, hi_open: bool = False) -> float:
    """Validate ``obj.name`` as a finite number in the stated range and store it as float.

    Plain YAML values (int, float) are accepted; anything else raises ValueError naming the
    field and the allowed range.
    """
    val = getattr(obj, name)
    cls = type(obj).__name__
    lo_s = "-inf" if lo is None else repr(lo)
    hi_s = "inf" if hi is None else repr(hi)
    rng = f"{'(' if (lo_open or lo is None) else '['}{lo_s}, {hi_s}{')' if (hi_open or hi is None) else ']'}"
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
        raise ValueError(f"{cls}.{name} = {val!r}: must be a finite number in {rng}")
    v = float(val)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ValueError(f"{cls}.{name} = {val!r}: must be in {rng}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ValueError(f"{cls}.{name} = {val!r}: must be in {rng}")
    object.__setattr__(obj, name, v)
    return v


def coerce_int(obj: Any, name: str, lo: int | None = None, hi: int | None = None) -> int:
    val = getattr(obj, name)
    cls = type(obj).__name__
    ok = isinstance(val, (int, np.integer)) and not isinstance(val, bool)
    if isinstance(val, float) and val.is_integer():
        ok, val = True, int(val)
    if not ok or (lo is not None and val < lo) or (hi is not None and val > hi):
        raise ValueError(f"{cls}.{name} = {val!r}: must be an integer in "
                         f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]")
    object.__setattr__(obj, name, int(val))
    return int(val)


def check_choice(obj: Any, name: str, choices: tuple) -> Any:
    val = getattr(obj, name)
    if val not in choices:
        raise ValueError(f"{type(obj).__name__}.{name} = {val!r}: must be one of {list(choices)}")
    return val


def check_bool(obj: Any, name: str) -> bool:
    val = getattr(obj, name)
    if not isinstance(val, (bool, np.bool_)):
        raise ValueError(f"{type(obj).__name__}.{name} = {val!r}: must be true or false")
    object.__setattr__(obj, name, bool(val))
    return bool(val)


def unwrap(angles) -> np.ndarray:
    """``np.unwrap`` of a 1-D sequence (period 2 pi), bit for bit: the same operations on
    Python floats (numpy's mod is Python's %), without numpy's per-call overhead on the
    short sequences of the guidance (a plan of 11-21 headings: ~10x faster)."""
    a = np.asarray(angles, dtype=float)
    if a.ndim != 1 or a.size > 256:
        return np.unwrap(a)
    return np.array(_unwrap_list(a.tolist()))


def _unwrap_list(v: list) -> list:
    out = v[:]
    pi, period = math.pi, 2 * math.pi
    acc = 0.0
    for k in range(1, len(v)):
        dd = v[k] - v[k - 1]
        ddmod = (dd + pi) % period - pi
        if ddmod == -pi and dd > 0:
            ddmod = pi
        acc += 0.0 if abs(dd) < pi else ddmod - dd
        out[k] = v[k] + acc
    return out


def interp_angle(t: np.ndarray, ts: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Linear interpolation of angles (continuous through +-pi), clamped at both ends."""
    return np.interp(t, ts, unwrap(angles))


def unwrap_near(angles: np.ndarray, ref: float) -> np.ndarray:
    """Unwrap a sequence and shift it by a multiple of 2 pi so angles[0] is within pi of ref.
    (Short 1-D sequences on Python floats, bit for bit: Python's round, like numpy's, rounds
    half to even.)"""
    a = np.asarray(angles, dtype=float)
    if a.ndim != 1 or a.size > 256:
        a = np.unwrap(a)
        if a.size:
            a = a - 2 * np.pi * np.round((a[0] - ref) / (2 * np.pi))
        return a
    if not a.size:
        return a.copy()
    v = _unwrap_list(a.tolist())
    q = (v[0] - float(ref)) / (2 * math.pi)
    if q != q or q in (math.inf, -math.inf):
        shift = 2 * math.pi * q       # numpy: a NaN / infinite shift makes every entry NaN
    else:
        shift = 2 * math.pi * round(q)
    return np.array([x - shift for x in v])


def wrap_pi(a: float) -> float:
    """Wrap a scalar to (-pi, pi]."""
    w = math.fmod(a + math.pi, 2 * math.pi)
    if w <= 0:
        w += 2 * math.pi
    return w - math.pi
