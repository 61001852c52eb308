"""Read a run log written by :class:`testbed.logs.run_log.RunLog` (no foxglove-sdk needed).

``read_run(path)`` walks the MCAP data section record by record, in file order, using the
``mcap`` package's record parsers (``mcap.records``) and decompressing chunks itself. It does
not use the summary section or seek, so it also reads logs whose writer was killed:

* a complete file ends with DataEnd/summary/Footer/magic -> ``RunRecord.complete = True``;
* a truncated file (SIGKILL, power loss, disk full) ends with a partly written record, or with
  a chunk whose header was never back-filled by the writer. Reading stops at the first record
  that extends past the end of the file or fails to parse, decompress, or pass its CRC; all
  records before it are returned, ``complete`` is False and ``error`` says what stopped it.

Why not ``mcap.reader.make_reader``: the seeking reader needs the summary (absent after a
kill) and falls back to the non-seeking one, which raises on the damaged tail from inside the
generator; a partly written chunk whose length fields are still placeholders can even be
misread as records. Checking each record's length against the bytes actually present, and each
chunk's size and CRC, is what makes the "stop cleanly at the damaged tail" rule safe.

Times are returned as simulated seconds (log time minus :data:`testbed.logs.run_log.LOG_EPOCH_NS`).
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Message, Metadata, Schema

from testbed.errors import TestbedError, one_line, read_bytes

try:  # both are dependencies of the mcap reader; import lazily so a missing one only hurts
    import zstandard
except ImportError:  # pragma: no cover
    zstandard = None
try:
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover
    lz4_frame = None

# Kept in sync with testbed.logs.run_log (imported here without pulling in foxglove).
LOG_EPOCH_NS = 946_684_800 * 1_000_000_000
MAGIC = b"\x89MCAP0\r\n"
STATE_FIELDS = ("t", "x", "y", "psi", "u", "v", "r")
LOG_LEVELS = {0: "unknown", 1: "debug", 2: "info", 3: "warning", 4: "error", 5: "fatal"}

__all__ = ["ChannelInfo", "Event", "LogError", "RunRecord", "read_run", "decode_log", "decode_frame_transform"]


class LogError(TestbedError):
    """A file that is not a readable run log (empty, not MCAP, undecodable messages, or
    without what the command needs); the message names the file."""


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    topic: str
    message_encoding: str
    schema_name: str | None
    schema_encoding: str | None


@dataclass(frozen=True)
class Event:
    t: float
    level: str  # unknown|debug|info|warning|error|fatal
    name: str
    message: str


@dataclass
class RunRecord:
    path: Path
    #: the metadata record "run" (empty if absent)
    metadata: dict[str, str]
    #: every metadata record by name
    metadata_records: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    attachment_media_types: dict[str, str]
    channels: list[ChannelInfo]
    message_counts: dict[str, int]
    #: vessel -> {"t","x","y","psi","u","v","r"} -> (N,) arrays (NED, SI)
    states: dict[str, dict[str, np.ndarray]]
    #: vessel -> {"t": (N,), "u": (N, n_thrusters)}
    thrust: dict[str, dict[str, np.ndarray]]
    events: list[Event]
    #: child frame -> {"t": (N,), "translation": (N,3), "rotation": (N,4) as x,y,z,w} (world NWU)
    transforms: dict[str, dict[str, np.ndarray]]
    #: every JSON topic -> decoded messages in file order
    json_messages: dict[str, list[dict[str, Any]]]
    #: True if the file was finished (DataEnd and footer present)
    complete: bool
    #: why reading stopped early (None for a complete file)
    error: str | None = None
    #: simulated time of the last message read
    t_end: float | None = None
    schemas: dict[str, bytes] = field(default_factory=dict)

    @property
    def topics(self) -> list[str]:
        return [c.topic for c in self.channels]

    @property
    def schema_names(self) -> dict[str, str | None]:
        return {c.topic: c.schema_name for c in self.channels}

    @property
    def vessels(self) -> list[str]:
        return list(self.states)


class _Damaged(Exception):
    pass


# ---------------------------------------------------------------- protobuf (wire format only)
def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = result = 0
    while True:
        if i >= len(buf):
            raise ValueError("truncated varint")
        b = buf[i]
        i += 1
        result |= (b & 0x7F) << shift
        if not b & 0x80:
            return result, i
        shift += 7


def _fields(buf: bytes) -> dict[int, list]:
    """Protobuf wire decode: field number -> list of raw values (int, bytes or float)."""
    out: dict[int, list] = {}
    i = 0
    while i < len(buf):
        key, i = _varint(buf, i)
        num, wt = key >> 3, key & 7
        if wt == 0:
            v, i = _varint(buf, i)
        elif wt == 1:
            (v,) = struct.unpack_from("<d", buf, i)
            i += 8
        elif wt == 2:
            n, i = _varint(buf, i)
            v = bytes(buf[i : i + n])
            i += n
        elif wt == 5:
            (v,) = struct.unpack_from("<f", buf, i)
            i += 4
        else:
            raise ValueError(f"unsupported wire type {wt}")
        out.setdefault(num, []).append(v)
    return out


def _last(f: dict[int, list], num: int, default):
    return f[num][-1] if num in f else default


def _timestamp_ns(buf: bytes | None) -> int:
    if buf is None:
        return 0
    f = _fields(buf)
    return int(_last(f, 1, 0)) * 1_000_000_000 + int(_last(f, 2, 0))


def decode_log(data: bytes) -> dict[str, Any]:
    """foxglove.Log (protobuf) -> {timestamp_ns, level, message, name, file, line}."""
    f = _fields(data)
    return {
        "timestamp_ns": _timestamp_ns(_last(f, 1, None)),
        "level": LOG_LEVELS.get(int(_last(f, 2, 0)), "unknown"),
        "message": _last(f, 3, b"").decode("utf-8"),
        "name": _last(f, 4, b"").decode("utf-8"),
        "file": _last(f, 5, b"").decode("utf-8"),
        "line": int(_last(f, 6, 0)),
    }


def decode_frame_transform(data: bytes) -> dict[str, Any]:
    """foxglove.FrameTransform (protobuf) -> {timestamp_ns, parent_frame_id, child_frame_id,
    translation (x,y,z), rotation (x,y,z,w)}."""
    f = _fields(data)
    tr = _fields(_last(f, 4, b""))
    ro = _fields(_last(f, 5, b""))
    return {
        "timestamp_ns": _timestamp_ns(_last(f, 1, None)),
        "parent_frame_id": _last(f, 2, b"").decode("utf-8"),
        "child_frame_id": _last(f, 3, b"").decode("utf-8"),
        "translation": tuple(float(_last(tr, k, 0.0)) for k in (1, 2, 3)),
        "rotation": tuple(float(_last(ro, k, 0.0)) for k in (1, 2, 3, 4)),
    }


# ---------------------------------------------------------------- MCAP framing
def _parse(cls, body: bytes, *args):
    """Parse one record body; a body shorter than its fields raises (EndOfFile/struct.error)."""
    return cls.read(ReadDataStream(io.BytesIO(body)), *args)


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        if zstandard is None:
            raise _Damaged("zstandard is not installed")
        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        if lz4_frame is None:
            raise _Damaged("lz4 is not installed")
        data = lz4_frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise _Damaged(f"unknown chunk compression {chunk.compression!r}")
    return data


def _records(buf: bytes, base: int):
    """Yield (offset, opcode, body) of the records in buf; raise _Damaged at a bad record."""
    pos = 0
    n = len(buf)
    while pos < n:
        if pos + 9 > n:
            raise _Damaged(f"partial record header at byte {base + pos}")
        opcode = buf[pos]
        (length,) = struct.unpack_from("<Q", buf, pos + 1)
        end = pos + 9 + length
        if end > n:
            raise _Damaged(
                f"record (opcode 0x{opcode:02x}) at byte {base + pos} needs {length} bytes, "
                f"only {n - pos - 9} present"
            )
        yield base + pos, opcode, buf[pos + 9 : end]
        pos = end


def read_run(path: str | Path, *, validate_crcs: bool = True) -> RunRecord:
    """Read a run log; see the module docstring for truncated files.

    :param validate_crcs: check chunk and attachment CRCs (cheap; a failing CRC is treated as
        the damaged tail of the file).
    """
    path = Path(path)
    data = read_bytes(path, LogError, "an MCAP run log")
    if not data:
        raise LogError(f"{path}: empty file; expected an MCAP run log")
    if not data.startswith(MAGIC):
        raise LogError(f"{path}: not an MCAP file (bad magic); expected an MCAP run log")

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    metadata_records: dict[str, dict[str, str]] = {}
    attachments: dict[str, bytes] = {}
    media_types: dict[str, str] = {}
    messages: list[tuple[int, int, bytes]] = []  # (channel_id, log_time, data)
    error: str | None = None
    data_end = False

    def handle(opcode: int, body: bytes, in_chunk: bool) -> None:
        if opcode == Opcode.SCHEMA:
            s = _parse(Schema, body)
            schemas[s.id] = s
        elif opcode == Opcode.CHANNEL:
            c = _parse(Channel, body)
            channels[c.id] = c
        elif opcode == Opcode.MESSAGE:
            m = _parse(Message, body, len(body))
            if m.channel_id not in channels:
                raise _Damaged(f"message on unknown channel {m.channel_id}")
            messages.append((m.channel_id, m.log_time, m.data))
        elif in_chunk:
            raise _Damaged(f"unexpected record 0x{opcode:02x} inside a chunk")
        elif opcode == Opcode.METADATA:
            md = _parse(Metadata, body)
            metadata_records[md.name] = dict(md.metadata)
        elif opcode == Opcode.ATTACHMENT:
            a = _parse(Attachment, body)
            (crc,) = struct.unpack("<I", body[-4:])  # mcap.records.Attachment drops the CRC
            if validate_crcs and crc != 0:
                # the CRC covers the record body up to (not including) the crc field
                if zlib.crc32(body[:-4]) != crc:
                    raise _Damaged(f"attachment {a.name!r}: CRC mismatch")
            attachments[a.name] = bytes(a.data)
            media_types[a.name] = a.media_type
        elif opcode == Opcode.CHUNK:
            ch = _parse(Chunk, body)
            raw = _decompress(ch)
            if len(raw) != ch.uncompressed_size:
                raise _Damaged("chunk size mismatch")
            if validate_crcs and ch.uncompressed_crc != 0 and zlib.crc32(raw) != ch.uncompressed_crc:
                raise _Damaged("chunk CRC mismatch")
            inner = list(_records(raw, 0))  # whole chunk or nothing
            n_msgs = len(messages)
            try:
                for _, op, b in inner:
                    handle(op, b, True)
            except Exception:
                del messages[n_msgs:]
                raise
        elif opcode in (
            Opcode.HEADER,
            Opcode.MESSAGE_INDEX,
            Opcode.CHUNK_INDEX,
            Opcode.ATTACHMENT_INDEX,
            Opcode.METADATA_INDEX,
            Opcode.STATISTICS,
            Opcode.SUMMARY_OFFSET,
            Opcode.FOOTER,
        ):
            pass
        elif opcode >= 0x80:
            pass  # private records: skip
        else:
            raise _Damaged(f"unknown opcode 0x{opcode:02x}")

    try:
        for offset, opcode, body in _records(data[len(MAGIC) :], len(MAGIC)):
            if opcode == Opcode.DATA_END:
                data_end = True
                break
            try:
                handle(opcode, body, False)
            except _Damaged as e:
                raise _Damaged(f"record 0x{opcode:02x} at byte {offset}: {e}") from None
            except Exception as e:  # parse/decompression errors of a damaged record
                raise _Damaged(f"record 0x{opcode:02x} at byte {offset}: {type(e).__name__}: {e}") from None
    except _Damaged as e:
        error = str(e)
    complete = data_end and error is None and data.endswith(MAGIC) and len(data) >= 2 * len(MAGIC)
    if error is None and not complete:
        error = "no DataEnd/footer: file was not closed"
    try:
        return _assemble(path, schemas, channels, metadata_records, attachments, media_types, messages, complete,
                         error)
    except (ValueError, TypeError, KeyError, AttributeError, IndexError, struct.error) as exc:
        # a well-framed MCAP whose messages are not what the testbed writes (a foreign log)
        raise LogError(f"{path}: messages cannot be decoded as a testbed run log: "
                       f"{type(exc).__name__}: {one_line(exc)}") from None


def _assemble(path, schemas, channels, metadata_records, attachments, media_types, messages, complete, error):
    infos = []
    for cid in sorted(channels):
        c = channels[cid]
        s = schemas.get(c.schema_id)
        infos.append(
            ChannelInfo(cid, c.topic, c.message_encoding, s.name if s else None, s.encoding if s else None)
        )
    by_id = {i.id: i for i in infos}
    counts = {i.topic: 0 for i in infos}
    json_messages: dict[str, list[dict]] = {}
    events: list[Event] = []
    tf_rows: dict[str, list] = {}
    t_end = None
    for cid, log_time, payload in messages:
        info = by_id[cid]
        counts[info.topic] += 1
        t = (log_time - LOG_EPOCH_NS) / 1e9
        t_end = t if t_end is None else max(t_end, t)
        if info.message_encoding == "json":
            json_messages.setdefault(info.topic, []).append(json.loads(payload))
        elif info.schema_name == "foxglove.Log":
            d = decode_log(payload)
            events.append(Event(t, d["level"], d["name"], d["message"]))
        elif info.schema_name == "foxglove.FrameTransform":
            d = decode_frame_transform(payload)
            tf_rows.setdefault(d["child_frame_id"], []).append((t, d["translation"], d["rotation"]))

    states: dict[str, dict[str, np.ndarray]] = {}
    thrust: dict[str, dict[str, np.ndarray]] = {}
    for info in infos:
        msgs = json_messages.get(info.topic, [])
        if info.schema_name == "testbed.VesselState" and info.topic.endswith("/state"):
            vessel = info.topic[1 : -len("/state")]
            states[vessel] = {
                k: np.array([np.nan if m.get(k) is None else m[k] for m in msgs], dtype=float)
                for k in STATE_FIELDS
            }
        elif info.schema_name == "testbed.Thrust" and info.topic.endswith("/thrust"):
            vessel = info.topic[1 : -len("/thrust")]
            n = max((sum(1 for k in m if k.startswith("u") and k[1:].isdigit()) for m in msgs), default=4)
            thrust[vessel] = {
                "t": np.array([m["t"] for m in msgs], dtype=float),
                "u": np.array(
                    [[np.nan if m.get(f"u{i}") is None else m[f"u{i}"] for i in range(1, n + 1)] for m in msgs],
                    dtype=float,
                ).reshape(len(msgs), n),
            }
    transforms = {
        child: {
            "t": np.array([r[0] for r in rows]),
            "translation": np.array([r[1] for r in rows]).reshape(-1, 3),
            "rotation": np.array([r[2] for r in rows]).reshape(-1, 4),
        }
        for child, rows in tf_rows.items()
    }
    return RunRecord(
        path=path,
        metadata=dict(metadata_records.get("run", {})),
        metadata_records=metadata_records,
        attachments=attachments,
        attachment_media_types=media_types,
        channels=infos,
        message_counts=counts,
        states=states,
        thrust=thrust,
        events=events,
        transforms=transforms,
        json_messages=json_messages,
        complete=complete,
        error=error,
        t_end=t_end,
        schemas={s.name: bytes(s.data) for s in schemas.values()},
    )
