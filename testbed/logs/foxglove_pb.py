"""Protobuf encoders of the Foxglove messages the run log writes at its rates (issue 15, item 3).

The run log (testbed/logs/run_log.py) writes a ``foxglove.FrameTransform`` per vessel and
record on /tf, and a ``foxglove.SceneUpdate`` of line strips per vessel and control instant
on /<vessel>/plan. Building the SDK's message objects (a ``Point3`` per point of a plan, a
``Vector3``, ``Quaternion`` and ``Timestamp`` per transform) costs far more than the message:
these functions write the protobuf bytes directly, from the fields, with the fixed parts
(frame ids, line styles) encoded once.

The bytes are *identical* to the SDK's ``encode()`` of the same message (proto3 as prost
writes it: fields in field-number order, scalars equal to their default, 0 / 0.0 / -0.0 /
false / "", left out, sub-messages that are set always written, NaN written with its bits);
``tests/test_log_encoding.py`` compares both on random and edge-case values, and the
channels carry the SDK's own schemas (testbed/logs/run_log.py ``make_channel``).
"""

from __future__ import annotations

import struct

import numba
import numpy as np

__all__ = ["stamp", "transform_head", "planar_transforms", "line_style", "scenes_of_lines", "warm_up"]

_F64 = struct.Struct("<d").pack


def _varint(n: int) -> bytes:
    if 0 <= n < 0x4000:                 # lengths: one or two bytes
        return bytes((n,)) if n < 0x80 else bytes(((n & 0x7F) | 0x80, n >> 7))
    n &= 0xFFFF_FFFF_FFFF_FFFF          # int64 in two's complement, as protobuf has it
    out = bytearray()
    while n >= 0x80:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def _field(tag: int, body: bytes) -> bytes:
    """A length-delimited field (sub-message, string) with a one-byte tag."""
    return bytes((tag,)) + _varint(len(body)) + body


def _doubles(values) -> bytes:
    """The double fields 1, 2, ... of a message (Vector3, Quaternion, Color), zeros left out."""
    return b"".join(bytes(((i + 1) << 3 | 1,)) + _F64(v) for i, v in enumerate(values) if v != 0.0)


def stamp(ns: int) -> bytes:
    """The ``timestamp`` field (number 1) of a log time [ns]: google.protobuf.Timestamp
    (ns // 1e9 s, ns % 1e9 ns), as the SDK's ``Timestamp(sec, nsec)``."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return _field(0x0A, (b"\x08" + _varint(sec) if sec else b"") + (b"\x10" + _varint(nsec) if nsec else b""))


def transform_head(parent_frame_id: str, child_frame_id: str) -> bytes:
    """The frame ids (fields 2 and 3) of a FrameTransform, encoded once per pair."""
    return b"".join(_field(tag, s.encode()) for tag, s in ((0x12, parent_frame_id), (0x1A, child_frame_id)) if s)


_ABS = np.uint64((1 << 63) - 1)
_BYTE = np.uint64(0xFF)


@numba.njit(inline="always", cache=True)
def _double_field(out, pos, tag, b):
    """A double field (tag, then the 8 bytes little-endian) from its bits; none for 0.0 and
    -0.0 (NaN is written)."""
    if not b & _ABS:
        return pos
    out[pos] = tag
    for j in range(8):
        out[pos + 1 + j] = (b >> np.uint64(8 * j)) & _BYTE
    return pos + 9


@numba.njit(inline="always", cache=True)
def _varint_nb(out, pos, n):
    while n >= 0x80:
        out[pos] = (n & 0x7F) | 0x80
        n >>= 7
        pos += 1
    out[pos] = n
    return pos + 1


@numba.njit(cache=True)
def _transforms(log_times, heads, head_ends, bits):
    rows, n = log_times.size, head_ends.size
    out = np.empty(rows * (heads.size + n * 64), np.uint8)     # a stamp and the rest: at most 62 bytes
    ends = np.empty(rows * n, np.int64)
    pos = 0
    for r in range(rows):
        sec, nsec = log_times[r] // 1_000_000_000, log_times[r] % 1_000_000_000
        for i in range(n):
            out[pos] = 0x0A                                   # timestamp {seconds, nanos}, as stamp()
            size_at = pos + 1
            pos += 2
            if sec:
                out[pos] = 0x08
                pos = _varint_nb(out, pos + 1, sec)
            if nsec:
                out[pos] = 0x10
                pos = _varint_nb(out, pos + 1, nsec)
            out[size_at] = pos - size_at - 1
            for k in range(head_ends[i - 1] if i else 0, head_ends[i]):
                out[pos] = heads[k]
                pos += 1
            j = 4 * (r * n + i)
            for tag, first, last in ((0x22, 0, 2), (0x2A, 2, 4)):    # translation {x, y}, rotation {z, w}
                out[pos] = tag
                size_at = pos + 1
                pos += 2
                for m in range(first, last):
                    pos = _double_field(out, pos, (m + 1) << 3 | 1, bits[j + m])     # x, y; z, w
                out[size_at] = pos - size_at - 1
            ends[r * n + i] = pos
    return out[:pos], ends


def planar_transforms(log_times, heads: list[bytes], values: np.ndarray) -> list[bytes]:
    """FrameTransform {timestamp, parent and child frame, translation (x, y, 0), rotation
    (0, 0, qz, qw)} for each record r (stamped with log_times[r] [ns], 0 <= log time < 2^63)
    and frame pair i (its :func:`transform_head`): ``values`` (records, pairs, 4) = x, y,
    qz, qw. Record after record."""
    v = np.ascontiguousarray(values, dtype=np.float64)
    data, ends = _transforms(np.asarray(log_times, dtype=np.int64), np.frombuffer(b"".join(heads), np.uint8),
                             np.cumsum([len(x) for x in heads]), v.reshape(-1).view(np.uint64))
    raw, stops = data.tobytes(), ends.tolist()
    return [raw[a:b] for a, b in zip([0] + stops[:-1], stops)]


def line_style(thickness: float, scale_invariant: bool, color, line_type: int = 0) -> tuple[bytes, bytes]:
    """The fixed fields of a LinePrimitive around its points: (type, identity pose,
    thickness, scale_invariant) before them, (color (r, g, b, a)) after. ``line_type``: 0
    line strip, 1 line loop, 2 line list."""
    pose = _field(0x0A, b"") + _field(0x12, _doubles((0.0, 0.0, 0.0, 1.0)))   # position 0, orientation w = 1
    head = ((b"\x08" + _varint(line_type) if line_type else b"") + _field(0x12, pose)
            + (b"\x19" + _F64(thickness) if thickness != 0.0 else b"") + (b"\x20\x01" if scale_invariant else b""))
    return head, _field(0x32, _doubles(color))


@numba.njit(cache=True)
def _point_fields(bits, n):
    """The Point3 fields (number 5 of LinePrimitive: tag, length, then x, y, z as fixed64
    with their tags, zeros left out) of n points from the bits of their (n, 3) doubles,
    and where each point's bytes end."""
    out = np.empty(n * 29, np.uint8)
    ends = np.empty(n, np.int64)
    pos = 0
    for i in range(n):
        out[pos] = 0x2A
        size_at = pos + 1
        pos += 2
        for k in range(3):
            pos = _double_field(out, pos, (k + 1) << 3 | 1, bits[3 * i + k])
        out[size_at] = pos - size_at - 1
        ends[i] = pos
    return out[:pos], ends


def scenes_of_lines(stamps: list[bytes], frame_id: str, entity_ids: list[str], lines: list, points: np.ndarray
                    ) -> list[bytes]:
    """One SceneUpdate {entities: [SceneEntity {timestamp, frame_id, id, lines}]} per
    entity: its :func:`stamp`, its id and its ``lines``, a sequence of (style from
    :func:`line_style`, number of points); ``points`` (all of them, 3) float, the lines'
    points one after the other, entity after entity."""
    xyz = np.ascontiguousarray(points, dtype=np.float64)
    data, ends = _point_fields(xyz.reshape(-1).view(np.uint64), len(xyz))
    data, ends = data.tobytes(), ends.tolist()
    frame = _field(0x12, frame_id.encode()) if frame_id else b""
    out = []
    k = start = 0
    for stamp_field, entity_id, entity_lines in zip(stamps, entity_ids, lines):
        body = [stamp_field, frame, _field(0x1A, entity_id.encode()) if entity_id else b""]
        for (head, tail), n in entity_lines:
            stop = ends[k + n - 1] if n else start
            body.append(_field(0x5A, head + data[start:stop] + tail))
            k, start = k + n, stop
        out.append(_field(0x12, b"".join(body)))
    return out


def warm_up() -> None:
    """Load (or compile, the first time; numba caches them beside this file) the encoders."""
    _point_fields(np.zeros(3, np.uint64), 1)
    planar_transforms([1], [transform_head("a", "b")], np.ones((1, 1, 4)))
