"""MCAP log of one run, written with foxglove-sdk so that it opens in Foxglove as is.

Conventions
-----------
* Numeric JSON fields are NED and SI (see :mod:`testbed.plant.frames`): ``x`` north [m], ``y`` east [m],
  ``psi`` clockwise from north [rad], body ``u, v, r`` forward/starboard/yaw-rate.
* Foxglove scenes (``/tf``, ``/scene/map``, ``/<vessel>/plan``) are drawn in the NWU z-up world
  frame named ``world``; every conversion goes through :mod:`testbed.plant.frames`.
* Time: the MCAP log time (and publish time) of a message logged at simulated time ``t`` [s] is
  ``LOG_EPOCH_NS + round(t * 1e9)`` with the fixed ``LOG_EPOCH_NS`` = 2000-01-01T00:00:00Z.
  Nothing depends on the wall clock, so reruns give byte-identical files. Time zero is legal
  in MCAP, and the writer here (mcap-rust 0.26) handles it, but a zero stamp means "unset" or
  "latest" to some tools (ROS tf convention; older MCAP writers, foxglove/mcap#924, #502), so
  the offset keeps every stamp nonzero; Foxglove (in UTC) shows the simulated time as the time
  of day (00:00:12.300 = t = 12.3 s). Foxglove message timestamps (``FrameTransform.timestamp``,
  ``SceneEntity.timestamp``, ``Log.timestamp``) use the same offset, so that transform look-ups
  agree with log times. JSON messages carry ``t`` in simulated seconds, *without* the offset.
  :func:`testbed.logs.log_reader.read_run` subtracts the offset again.
* Each log has its own :class:`foxglove.Context`, so several logs can be written in one process.

Writing
-------
A ``log_*`` call takes its inputs (copied; :meth:`RunLog.log_vessels` keeps its arrays) and
queues the call; :meth:`RunLog.flush` (once per simulated second in a run) and
:meth:`RunLog.close` encode the queued calls and write their messages, in the order of the
calls, so the file is the one writing each call at once would give. Encoding in batches is
what makes the log cheap: the calls of one kind are rendered together, the JSON records of
floats (states, thrust, plans, estimates, tracking errors, solve times) by compiled code
(testbed/logs/fast_json.py), the /tf transforms and the plans' scenes as protobuf bytes
(testbed/logs/foxglove_pb.py), both byte for byte what the generic path (``json.dumps``) and
the SDK's ``encode()`` write. Every channel takes the encoded bytes (:func:`make_channel`).
With a live view attached, or ``_MAX_QUEUED`` calls queued, the messages are written at once.

Flushing and crashes
--------------------
Messages are collected into zstd-compressed chunks of at most ``CHUNK_SIZE`` uncompressed bytes.
:meth:`RunLog.flush` writes the queued messages, closes the current chunk and flushes the file,
so everything logged before it is on disk as complete, CRC-protected chunks; after a SIGKILL
only the data logged since the last flush (plus possibly a partly written chunk at the tail) is
lost, and :func:`testbed.logs.log_reader.read_run` reads up to the damaged tail. Metadata and
attachments are written (and flushed) when the log is opened.
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove.messages import (
    Color,
    CubePrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from testbed.logs import fast_json, flat_json, foxglove_pb
from testbed.plant import frames

__all__ = [
    "LOG_EPOCH_NS",
    "WORLD_FRAME",
    "CHUNK_SIZE",
    "SCHEMAS",
    "RunLog",
    "sim_time_to_ns",
    "ns_to_sim_time",
    "make_channel",
]

#: Fixed offset added to simulated time for MCAP log times: 2000-01-01T00:00:00Z in ns.
LOG_EPOCH_NS: int = 946_684_800 * 1_000_000_000
#: Name of the NWU z-up world frame of Foxglove scenes.
WORLD_FRAME = "world"
#: Target uncompressed chunk size [bytes]. flush() closes chunks earlier; this bounds what is
#: held in memory (and lost on a crash) between flushes.
CHUNK_SIZE = 256 * 1024
#: zstd level of the chunks: level 1 compresses the log's chunks (a second of messages
#: each) as well as the default 3 (595.7 -> 591.9 kB for a 60 s S3 run) in a third of the time.
ZSTD_LEVEL = 1
#: Calls queued at most before their messages are written without waiting for a flush.
_MAX_QUEUED = 4096
#: Name of the MCAP metadata record with the run's metadata.
METADATA_NAME = "run"

_JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
# Foxglove derives message-path datatypes from these schemas and rejects a property whose
# "type" is a list (e.g. ["number", "null"]) or "null", so every property has one plain type;
# values may still be null (non-finite numbers, unknown fields), as the descriptions say.
_T = {"type": "number", "description": "simulated time [s] (no epoch offset)"}


def _schema(title: str, description: str, properties: dict, required: list[str], **extra) -> dict:
    return {
        "$schema": _JSON_SCHEMA_DIALECT,
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
        **extra,
    }


def _num(desc: str) -> dict:
    return {"type": "number", "description": desc + "; null if not finite"}


def _xy_arrays(desc: str, with_psi: bool) -> dict:
    props = {
        "x": {"type": "array", "items": {"type": "number"}, "description": "north [m], NED"},
        "y": {"type": "array", "items": {"type": "number"}, "description": "east [m], NED"},
    }
    if with_psi:
        props["psi"] = {
            "type": "array",
            "items": {"type": "number"},
            "description": "heading, clockwise from north [rad], NED",
        }
    return {"type": "object", "description": desc, "properties": props}


#: JSON schemas of the JSON channels, keyed by schema name (= the schema's "title").
SCHEMAS: dict[str, dict] = {
    "testbed.VesselState": _schema(
        "testbed.VesselState",
        "Vessel pose (NED) and body velocity (FRD), SI units.",
        {
            "t": _T,
            "x": _num("north position [m], NED"),
            "y": _num("east position [m], NED"),
            "psi": _num("heading, clockwise from north [rad], NED"),
            "u": _num("surge velocity, body forward [m/s]"),
            "v": _num("sway velocity, body starboard [m/s]"),
            "r": _num("yaw rate, clockwise seen from above [rad/s]"),
        },
        ["t", "x", "y", "psi", "u", "v", "r"],
    ),
    "testbed.Estimate": _schema(
        "testbed.Estimate",
        "The agent's own navigation estimate (its EKF on measurements and commanded thrust), "
        "NED pose and body velocity, SI units; compare with /<vessel>/state, the truth.",
        {
            "t": _T,
            "x": _num("estimated north position [m], NED"),
            "y": _num("estimated east position [m], NED"),
            "psi": _num("estimated heading, clockwise from north [rad], NED"),
            "u": _num("estimated surge velocity [m/s]"),
            "v": _num("estimated sway velocity [m/s]"),
            "r": _num("estimated yaw rate [rad/s]"),
            "position_sigma": _num("sqrt of the trace of the position covariance [m]"),
            "own_margin": _num("extra distance the local planner kept from obstacles for the "
                               "vessel's own position uncertainty [m] (integrity filter)"),
        },
        ["t", "x", "y", "psi", "u", "v", "r", "position_sigma", "own_margin"],
    ),
    "testbed.Thrust": _schema(
        "testbed.Thrust",
        "Thrust commanded at the four actuators (the agent's command, clipped to the limits and "
        "held between control instants), N; /<vessel>/thrust_applied has the force produced.",
        {"t": _T, **{f"u{i}": _num(f"thruster {i} force [N]") for i in range(1, 5)}},
        ["t", "u1", "u2", "u3", "u4"],
        additionalProperties={"type": "number", "description": "further thrusters u5.. [N]"},
    ),
    "testbed.ThrustApplied": _schema(
        "testbed.ThrustApplied",
        "Force each thruster produces (after thruster dynamics, asymmetry and faults), N; equal to "
        "the command on ideal thrusters.",
        {"t": _T, **{f"u{i}": _num(f"thruster {i} force produced [N]") for i in range(1, 5)}},
        ["t", "u1", "u2", "u3", "u4"],
        additionalProperties={"type": "number", "description": "further thrusters u5.. [N]"},
    ),
    "testbed.TrackingError": _schema(
        "testbed.TrackingError",
        "Per control instant t_k, the terms of the paper's KPIs (eq. 33-35) before averaging: "
        "where the vessel is against where the previous instant's reference told it to be "
        "(p(t_k) - p_d(k|k-1)), and the local planner's reference against the global one, one "
        "step ahead (p_d(k+1|k) - p~(k+1|k)). True state, NED, SI.",
        {
            "t": _T,
            "position_error": _num("||p(t_k) - p_d(k|k-1)|| [m] (control RMSE term, eq. 34); "
                                   "null at the first instant"),
            "heading_error": _num("wrap(psi(t_k) - psi_d(k|k-1)) [rad] (heading RMSE term, eq. 35); "
                                  "null at the first instant"),
            "heading_reference": _num("psi_d(k|k-1), the heading reference for this instant [rad]; "
                                      "null at the first instant"),
            "guidance_error": _num("||p_d(k+1|k) - p~(k+1|k)|| [m] (guidance RMSE term, eq. 33)"),
        },
        ["t", "position_error", "heading_error", "heading_reference", "guidance_error"],
    ),
    "testbed.Reference": _schema(
        "testbed.Reference",
        "Planner/controller reference over the horizon and predicted trajectory, NED, SI.",
        {
            "t": _T,
            "reference": _xy_arrays("reference poses over the horizon", True),
            "predicted": _xy_arrays("predicted positions over the horizon", False),
            "global_reference": _xy_arrays("global (formation) reference; null if none", True),
        },
        ["t", "reference", "predicted"],
    ),
    "testbed.SolverDiagnostics": _schema(
        "testbed.SolverDiagnostics",
        "Diagnostics of one solve of an optimisation-based component.",
        {
            "t": _T,
            "solve_time_ms": _num("wall-clock solve time [ms]"),
            "iterations": {"type": "integer", "description": "solver iterations [-]; null if unknown"},
            "status": {"type": "string", "description": "solver status text; null if unknown"},
            "fallback": {"type": "boolean", "description": "a fallback command was used"},
            "failed": {"type": "boolean", "description": "the solve failed"},
        },
        ["t", "solve_time_ms", "iterations", "status", "fallback", "failed"],
    ),
    "testbed.Kpis": _schema(
        "testbed.Kpis",
        "Key performance indicators; units are given by the KPI names (e.g. *_m, *_s, *_rad).",
        {"t": _T},
        ["t"],
        additionalProperties={"description": "KPI value (number, bool, string, array or null)"},
    ),
}

# the keys of the flat records after "t" (testbed/logs/flat_json.py)
_STATE_KEYS = ("x", "y", "psi", "u", "v", "r")
_ESTIMATE_KEYS = ("x", "y", "psi", "u", "v", "r", "position_sigma", "own_margin")
_ERROR_KEYS = ("position_error", "heading_error", "heading_reference", "guidance_error")
_SOLVER_FIELDS = ("t", "solve_time_ms", "iterations", "status", "fallback", "failed")
_SOLVER_KEYS = frozenset(_SOLVER_FIELDS[1:])
# the types of solve time and iterations whose solver records are rendered (others: generic)
_FLOAT_OR_NONE = (float, type(None))
_INT_OR_NONE = (int, type(None))

_LEVELS = {
    "debug": LogLevel.Debug,
    "info": LogLevel.Info,
    "warning": LogLevel.Warning,
    "warn": LogLevel.Warning,
    "error": LogLevel.Error,
    "fatal": LogLevel.Fatal,
}

# Colours (r, g, b, a)
_WALL = (0.55, 0.55, 0.6, 1.0)
_OBSTACLE = (0.85, 0.35, 0.2, 1.0)
_HULL = (0.95, 0.95, 0.95, 0.9)
_REFERENCE = (0.2, 0.8, 0.3, 1.0)
_PREDICTED = (1.0, 0.6, 0.1, 1.0)
_GLOBAL_REF = (0.6, 0.6, 0.6, 0.7)
# the plan's line strips (testbed/logs/foxglove_pb.py), in the order they are drawn
_PLAN_STYLES = {"global": foxglove_pb.line_style(2.0, True, _GLOBAL_REF),
                "reference": foxglove_pb.line_style(3.0, True, _REFERENCE),
                "predicted": foxglove_pb.line_style(3.0, True, _PREDICTED)}
_PLAN_Z = 0.05  # plans are drawn a little above the water surface [m]


def sim_time_to_ns(t: float) -> int:
    """Simulated time [s] -> MCAP log time [ns] (with the fixed :data:`LOG_EPOCH_NS`)."""
    return LOG_EPOCH_NS + int(round(float(t) * 1e9))


def ns_to_sim_time(ns: int) -> float:
    """MCAP log time [ns] -> simulated time [s]."""
    return (int(ns) - LOG_EPOCH_NS) * 1e-9


def _stamp(t: float) -> Timestamp:
    ns = sim_time_to_ns(t)
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _color(c) -> Color:
    return Color(r=c[0], g=c[1], b=c[2], a=c[3])


def _jsonable(v: Any) -> Any:
    """numpy -> plain Python; non-finite floats -> None (strict JSON has no NaN/Inf).

    Fast paths (same output): plain floats, and float arrays without a non-finite value,
    which become their ``tolist()`` without a walk over every element."""
    tv = type(v)
    if tv is float:
        return v if math.isfinite(v) else None
    if tv is np.ndarray and v.dtype.kind == "f" and bool(np.isfinite(v).all()):
        return v.tolist()
    if tv is np.float64:
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else None
    if v is None or isinstance(v, str):
        return v
    return str(v)


def _dumps(obj: Any) -> bytes:
    return json.dumps(_jsonable(obj), allow_nan=False, separators=(",", ":")).encode("utf-8")


def _world_points(xy_ned: np.ndarray, z: float = 0.0) -> list[Point3]:
    xy = frames.ned_to_world_xy(np.asarray(xy_ned, dtype=float).reshape(-1, 2)).tolist()
    z = float(z)
    return [Point3(x=px, y=py, z=z) for px, py in xy]


def _columns(a, names: Sequence[str]) -> dict[str, list[float]] | None:
    if a is None:
        return None
    arr = np.asarray(a, dtype=float).reshape(-1, len(names))
    return {n: arr[:, i] for i, n in enumerate(names)}


def _records(keys: tuple[str, ...], t, values: np.ndarray) -> list[bytes]:
    """Flat JSON records {"t": t, keys[0]: row[0], ...} of the rows of ``values``, ``t`` one
    time or one per row (by testbed/logs/fast_json.py; by flat_json if a value is subnormal)."""
    out = fast_json.records(keys, t, values)
    if out is None:
        ts = np.broadcast_to(np.asarray(t, dtype=float), len(values)).tolist()
        out = [(flat_json.head(ti) + flat_json.tail(keys, row)).encode("ascii") for ti, row in zip(ts, values.tolist())]
    return out


class _Call:
    """A queued ``log_*`` call whose messages are rendered together with the other queued
    calls of its kind (:meth:`RunLog._write_queued`): its time, its inputs (copies) and,
    once rendered, its messages and their (topic, kind)."""

    __slots__ = ("t", "topics", "messages")

    def __init__(self, t: float) -> None:
        self.t = t
        self.topics: list[tuple[str, str]] = []
        self.messages: list[bytes] | None = None


class _Step(_Call):
    """log_step: the vessels' poses and velocities (n, 3), the forces given (u, u_applied
    per vessel: (m, L) or, of different lengths, a list)."""

    __slots__ = ("eta", "nu", "forces", "key")

    def __init__(self, t: float, names: tuple, eta: np.ndarray, nu: np.ndarray, forces, present: tuple) -> None:
        super().__init__(t)
        self.eta, self.nu, self.forces = eta, nu, forces
        #: what the calls rendered in one batch share: vessels, forces given (u and u_applied
        #: per vessel), their length ((L,) for an array of forces, each one's for a list)
        self.key = (names, present, forces.shape[1:] if isinstance(forces, np.ndarray) else tuple(map(len, forces)))


class _Plan(_Call):
    __slots__ = ("vessel", "ref", "pred", "glob")

    def __init__(self, t: float, vessel: str, ref: np.ndarray, pred: np.ndarray, glob: np.ndarray | None) -> None:
        super().__init__(t)
        self.vessel, self.ref, self.pred, self.glob = vessel, ref, pred, glob


class _Flat(_Call):
    """A flat record of floats (None and non-finite ones null): estimate, tracking error."""

    __slots__ = ("topic", "schema", "keys", "values")

    def __init__(self, t: float, topic: str, schema: str, keys: tuple[str, ...], values: list) -> None:
        super().__init__(t)
        self.topic, self.schema, self.keys, self.values = topic, schema, keys, values


class _Solver(_Call):
    """A solver record whose solve time is a float or None and iterations an int or None."""

    __slots__ = ("topic", "fields")

    def __init__(self, t: float, topic: str, fields: tuple) -> None:
        super().__init__(t)
        self.topic, self.fields = topic, fields


class RunLog:
    """The MCAP log of one run. See the module docstring for frames, time and flushing.

    After :meth:`close` every ``log_*`` and :meth:`flush` call is a silent no-op.

    :param path: output file; overwritten if it exists.
    :param metadata: string key/values, written as the MCAP metadata record ``"run"``.
    :param attachments: name -> bytes; media type from the name's extension
        (``.xml`` -> application/xml, ``.yaml``/``.yml`` -> application/yaml, ``.json`` ->
        application/json, ``.txt`` -> text/plain, else application/octet-stream).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        metadata: Mapping[str, str],
        attachments: Mapping[str, bytes] | None = None,
    ) -> None:
        self.path = Path(path)
        self._closed = True  # until the writer exists, close() has nothing to do
        bad = {k: v for k, v in metadata.items() if not (isinstance(k, str) and isinstance(v, str))}
        if bad:
            raise TypeError(f"metadata keys and values must be str, got {bad!r}")
        self._ctx = foxglove.Context()
        options = MCAPWriteOptions(
            compression=MCAPCompression.Zstd,
            compression_level=ZSTD_LEVEL,
            chunk_size=CHUNK_SIZE,
            compression_threads=0,  # single-threaded zstd: deterministic output, no thread pool
        )
        self._writer = foxglove.open_mcap(
            self.path, allow_overwrite=True, context=self._ctx, writer_options=options
        )
        self._closed = False
        if metadata:
            self._writer.write_metadata(METADATA_NAME, dict(metadata))
        for name, data in (attachments or {}).items():
            self._writer.attach(
                log_time=LOG_EPOCH_NS,
                create_time=LOG_EPOCH_NS,
                name=name,
                media_type=_media_type(name),
                data=bytes(data),
            )
        #: topic -> (kind, channel in this log's context); kind as in :func:`make_channel`
        self._channels: dict[str, tuple[str, Any]] = {}
        #: the live view (testbed.logs.live.LiveServer) mirroring every channel, or None
        self._live = None
        self._twins: dict[str, Any] = {}
        #: topic -> the function logging one encoded message on it (:meth:`_out`)
        self._outs: dict[str, Any] = {}
        #: per vessel: its topics and /tf frame ids, encoded once (:meth:`_vessel`)
        self._vessels: dict[str, tuple] = {}
        #: (vessels, thrust present, calls) -> :meth:`_step_layout`
        self._step_layouts: dict[tuple, tuple] = {}
        #: vessel -> the topics of its plan; solver topic -> its topics
        self._plan_topics: dict[str, list[tuple[str, str]]] = {}
        self._solver_topics: dict[str, list[tuple[str, str]]] = {}
        #: (iterations, status, fallback, failed) -> the end of a solver record (a solver repeats a few)
        self._solver_tails: dict[tuple, bytes] = {}
        #: how the queued calls of each kind are rendered, together
        self._render = {_Step: self._render_steps, _Plan: self._render_plans, _Solver: self._render_solvers,
                        _Flat: self._render_flat}
        self._static_update: bytes | None = None
        #: the calls whose messages are not written yet (:meth:`_queue`)
        self._pending: deque = deque()
        self._last_stamp: tuple[int, bytes] = (-1, b"")
        for topic, kind in (("/tf", "tf"), ("/scene/map", "scene"), ("/events", "log")):
            self._channel(topic, kind)
        self._writer.flush()
        fast_json.warm_up()        # the compiled encoders, loaded before the first message
        foxglove_pb.warm_up()

    # ---------------------------------------------------------------- plumbing
    def _channel(self, topic: str, kind: str):
        entry = self._channels.get(topic)
        if entry is None:
            entry = (kind, make_channel(self._ctx, topic, kind))
            self._channels[topic] = entry
            if self._live is not None:
                self._twins[topic] = self._live.channel(topic, kind)
        return entry[1]

    def _out(self, topic: str, kind: str):
        """The function ``(data, log_time)`` that logs one encoded message (bytes, log time
        [ns]) on ``topic`` (created as ``kind`` on first use) to the MCAP and, with a live
        view attached, to its twin channel on the live server."""
        fn = self._outs.get(topic)
        if fn is None:
            mcap = self._channel(topic, kind).base.log
            if self._live is None:
                fn = mcap
            else:
                twin = self._twins[topic].base.log

                def fn(data: bytes, log_time: int) -> None:
                    mcap(data, log_time)
                    twin(data, log_time)
            self._outs[topic] = fn
        return fn

    def _emit(self, topic: str, kind: str, data: bytes, log_time: int) -> None:
        self._out(topic, kind)(data, log_time)

    def _queue(self, write, *args) -> None:
        """Queue ``write(*args)``, the writing of one call's messages (see "Writing" in the
        module docstring); written at once with a live view attached or a full queue."""
        q = self._pending
        q.append((write, args))
        if self._live is not None or len(q) >= _MAX_QUEUED:
            self._write_queued()

    def _write_queued(self) -> None:
        """Encode and log the queued messages, in the order of their calls; the calls of one
        kind rendered together first."""
        q = self._pending
        kinds: dict[type, list[_Call]] = {}
        for _, args in q:
            if args and isinstance(args[0], _Call) and args[0].messages is None:
                kinds.setdefault(type(args[0]), []).append(args[0])
        for kind, calls in kinds.items():
            self._render[kind](calls)
        while q:                    # one by one: an interrupted pass leaves the rest queued
            write, args = q.popleft()
            write(*args)

    def _write_call(self, call: _Call) -> None:
        if call.messages is None:
            self._render[type(call)]([call])
        ns = sim_time_to_ns(call.t)
        outs, out = self._outs, self._out
        for (topic, kind), data in zip(call.topics, call.messages):
            (outs.get(topic) or out(topic, kind))(data, ns)

    def _queue_json(self, topic: str, schema_name: str, t: float, msg: dict) -> None:
        """The generic path: any JSON-able record (numpy values, nesting; non-finite ->
        null), encoded now (its values may change after the call)."""
        self._queue(self._emit, topic, schema_name, _dumps(msg), sim_time_to_ns(t))

    def _stamp_field(self, ns: int) -> bytes:
        """The protobuf timestamp of log time ``ns``; the last one is kept (the records and
        the plans of one instant share it)."""
        if self._last_stamp[0] != ns:
            self._last_stamp = (ns, foxglove_pb.stamp(ns))
        return self._last_stamp[1]

    def _vessel(self, name: str) -> tuple:
        """(/tf frame ids, /<name>/state, /<name>/thrust, /<name>/thrust_applied), made once."""
        v = self._vessels.get(name)
        if v is None:
            v = self._vessels[name] = (foxglove_pb.transform_head(WORLD_FRAME, str(name)), f"/{name}/state",
                                       f"/{name}/thrust", f"/{name}/thrust_applied")
        return v

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> schema name of every channel logged to so far (in creation order; the
        queued messages are written first)."""
        if not self._closed:
            self._write_queued()
        return {t: _KIND_SCHEMA.get(kind, kind) for t, (kind, _) in self._channels.items()}

    def attach_live(self, live) -> None:
        """Mirror this log to a live view (:class:`testbed.logs.live.LiveServer`): every
        channel gets a twin with the same topic and schema in the server's own context, and
        every message logged from now on goes to both, at once. The static scene logged so
        far is sent to the live view again (now and whenever a client subscribes to it
        later), without being repeated in the MCAP."""
        if self._closed or self._live is live:
            return
        self._write_queued()        # what was logged before goes to the MCAP only
        self._live = live
        for topic, (kind, _) in self._channels.items():
            self._twins[topic] = live.channel(topic, kind)
        self._outs.clear()
        self.resend_static(0.0)

    def resend_static(self, t: float) -> None:
        """Send the static scene (map and hulls) to the live view only (for late clients)."""
        if self._live is not None and self._static_update is not None and not self._closed:
            self._twins["/scene/map"].log(self._static_update, log_time=sim_time_to_ns(t))

    # ---------------------------------------------------------------- content
    def static_scene(
        self,
        walls: Sequence[np.ndarray],
        obstacles: Sequence[np.ndarray],
        hulls: Mapping[str, tuple[float, float, float]],
        *,
        t: float = 0.0,
        wall_height: float = 0.5,
        obstacle_height: float = 0.5,
    ) -> None:
        """Map and hulls on ``/scene/map``.

        Walls (NED polylines, (N, 2)) become line strips at the waterline and at ``wall_height``
        with vertical posts at the vertices; obstacles (NED polygons, (N, 2), closed or not)
        become extruded wireframes (line loops at the bottom and top, vertical edges). Map
        entities are in frame ``world``. Each hull is a frame-locked cube of (length, beam,
        height) centred on the origin of the vessel's own frame ``<vessel>`` (moved by /tf),
        with its name as a label.
        """
        if self._closed:
            return
        stamp = _stamp(t)
        wall_lines, obstacle_lines = [], []
        for w in walls:
            w = np.asarray(w, dtype=float).reshape(-1, 2)
            if len(w) < 2:
                continue
            wall_lines += _extruded(w, wall_height, LinePrimitiveLineType.LineStrip, _WALL)
        for o in obstacles:
            o = np.asarray(o, dtype=float).reshape(-1, 2)
            if len(o) > 1 and np.allclose(o[0], o[-1]):
                o = o[:-1]
            if len(o) < 2:
                continue
            obstacle_lines += _extruded(o, obstacle_height, LinePrimitiveLineType.LineLoop, _OBSTACLE)
        entities = [
            SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id="map/walls", lines=wall_lines),
            SceneEntity(
                timestamp=stamp, frame_id=WORLD_FRAME, id="map/obstacles", lines=obstacle_lines
            ),
        ]
        for name, (length, beam, height) in hulls.items():
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=str(name),
                    id=f"hull/{name}",
                    frame_locked=True,
                    cubes=[
                        CubePrimitive(
                            pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)),
                            size=Vector3(x=float(length), y=float(beam), z=float(height)),
                            color=_color(_HULL),
                        )
                    ],
                    texts=[
                        TextPrimitive(
                            pose=Pose(
                                position=Vector3(z=float(height)), orientation=Quaternion(w=1.0)
                            ),
                            billboard=True,
                            font_size=14.0,
                            scale_invariant=True,
                            color=_color(_HULL),
                            text=str(name),
                        )
                    ],
                )
            )
        self._static_update = SceneUpdate(entities=entities).encode()
        self._queue(self._emit, "/scene/map", "scene", self._static_update, sim_time_to_ns(t))

    def log_step(self, t: float, states: Mapping[str, Mapping[str, Any]]) -> None:
        """Per vessel: /tf world -> <vessel>, /<vessel>/state, /<vessel>/thrust and
        /<vessel>/thrust_applied.

        ``states[name]`` has ``eta`` = [x, y, psi] NED, ``nu`` = [u, v, r] body FRD, ``u`` =
        thruster commands (4,) [N] and optionally ``u_applied`` = the force each thruster
        produces (4,) [N].
        """
        if self._closed:
            return
        rows = list(states.values())
        n = len(rows)
        forces = [s.get(key) for s in rows for key in ("u", "u_applied")]
        present = tuple(u is not None for u in forces)
        forces = [u for u in forces if u is not None]
        if len({np.size(u) for u in forces}) == 1:
            forces = np.array(forces, dtype=float).reshape(len(forces), -1)
        else:
            forces = [np.array(u, dtype=float).reshape(-1) for u in forces]
        self._queue(self._write_call, _Step(float(t), tuple(states), np.array([s["eta"] for s in rows], dtype=float)
                                            .reshape(n, 3), np.array([s["nu"] for s in rows], dtype=float).reshape(n, 3),
                                            forces, present))

    def log_vessels(self, t: float, names: Sequence[str], eta: np.ndarray, nu: np.ndarray,
                    u: np.ndarray | None = None, u_applied: np.ndarray | None = None) -> None:
        """:meth:`log_step` of arrays, row i for vessel ``names[i]``: ``eta`` and ``nu`` (n, 3),
        ``u`` and ``u_applied`` (n, thrusters) or None. The arrays are kept, not copied, until
        the messages are written: pass arrays that nothing changes afterwards."""
        if self._closed:
            return
        n = len(names)
        eta, nu = np.asarray(eta, dtype=float).reshape(n, 3), np.asarray(nu, dtype=float).reshape(n, 3)
        given = [f for f in (u, u_applied) if f is not None]
        forces = np.empty((n * len(given), given[0].shape[1] if given else 0))
        for k, f in enumerate(given):
            forces[k::len(given)] = f
        self._queue(self._write_call, _Step(float(t), tuple(names), eta, nu, forces,
                                            (u is not None, u_applied is not None) * n))

    def _render_steps(self, steps: list[_Step]) -> None:
        """Batches of the calls with the same vessels and thrusters: their states, forces and
        transforms in one rendering each."""
        groups: dict[tuple, list[_Step]] = {}
        for c in steps:
            groups.setdefault(c.key, []).append(c)
        for (names, present, shape), group in groups.items():
            R, n, m = len(group), len(names), sum(present)
            t = np.array([c.t for c in group])
            eta, nu = np.array([c.eta for c in group]), np.array([c.nu for c in group])     # (records, n, 3)
            world = frames.ned_to_world_pose(eta)
            # frames.yaw_quaternion_world(theta) = [cos(theta / 2), 0, 0, sin(theta / 2)], all at once
            half = world[..., 2] / 2
            pool = foxglove_pb.planar_transforms(
                [sim_time_to_ns(x) for x in t.tolist()], [self._vessel(v)[0] for v in names],
                np.stack((world[..., 0], world[..., 1], np.sin(half), np.cos(half)), axis=-1))
            pool += _records(_STATE_KEYS, np.repeat(t, n), np.concatenate((eta, nu), axis=2).reshape(-1, 6))
            if isinstance(group[0].forces, np.ndarray):
                pool += _records(flat_json.thrust_keys(shape[0]), np.repeat(t, m),
                                 np.concatenate([c.forces for c in group]))
            else:
                pool += [_records(flat_json.thrust_keys(len(u)), c.t, u.reshape(1, -1))[0]
                         for c in group for u in c.forces]
            layout = self._step_layouts.get((names, present, R))
            if layout is None:
                layout = self._step_layouts[(names, present, R)] = self._step_layout(names, present, R)
            topics, where = layout
            for c, idx in zip(group, where):
                c.topics, c.messages = topics, [pool[k] for k in idx]

    def _step_layout(self, names: tuple, present: tuple, calls: int) -> tuple[list, list[list[int]]]:
        """The (topic, kind) of each message of a log_step call, in order, and where the
        messages of each of ``calls`` calls rendered together are in their pool (all
        transforms, all states, all forces given, call after call)."""
        topics, first = [], []
        n, m = len(names), sum(present)
        for i, name in enumerate(names):
            _, state, thrust, applied = self._vessel(name)
            topics += [("/tf", "tf"), (state, "testbed.VesselState")]
            topics += [tk for tk, p in zip(((thrust, "testbed.Thrust"), (applied, "testbed.ThrustApplied")),
                                          present[2 * i:2 * i + 2]) if p]
            first += [(i, n), (calls * n + i, n)]
            first += [(2 * calls * n + k, m) for k in range(sum(present[:2 * i]), sum(present[:2 * i + 2]))]
        return topics, [[k + r * step for k, step in first] for r in range(calls)]

    def log_plan(
        self,
        t: float,
        vessel: str,
        reference: np.ndarray,
        predicted: np.ndarray,
        global_reference: np.ndarray | None = None,
    ) -> None:
        """Horizon of one vessel: SceneUpdate on /<vessel>/plan (frame ``world``; reference
        green, prediction orange, global reference grey) and JSON /<vessel>/reference.

        ``reference`` (N, 3) [x, y, psi] NED, ``predicted`` (M, 2) [x, y] NED,
        ``global_reference`` (K, 3) NED or None.
        """
        if self._closed:
            return
        self._queue(self._write_call, _Plan(
            float(t), str(vessel), np.array(reference, dtype=float).reshape(-1, 3),
            np.array(predicted, dtype=float).reshape(-1, 2),
            None if global_reference is None else np.array(global_reference, dtype=float).reshape(-1, 3)))

    def _render_plans(self, plans: list[_Plan]) -> None:
        """The scenes of the calls in one batch, their records in one per shape of plan."""
        lines, xy = [], []
        for p in plans:
            lines.append([])
            for key, a in (("global", p.glob), ("reference", p.ref), ("predicted", p.pred)):
                if a is not None and len(a) > 1:
                    lines[-1].append((_PLAN_STYLES[key], len(a)))
                    xy.append(a[:, :2])
        points = np.empty((sum(len(a) for a in xy), 3))
        if xy:
            points[:, :2] = frames.ned_to_world_xy(np.concatenate(xy))
        points[:, 2] = _PLAN_Z
        scenes = foxglove_pb.scenes_of_lines([self._stamp_field(sim_time_to_ns(p.t)) for p in plans], WORLD_FRAME,
                                             [f"plan/{p.vessel}" for p in plans], lines, points)
        groups: dict[tuple, list[int]] = {}
        for i, p in enumerate(plans):
            groups.setdefault((len(p.ref), len(p.pred), None if p.glob is None else len(p.glob)), []).append(i)
        records: list = [None] * len(plans)
        for key, members in groups.items():
            group = [plans[i] for i in members]
            out = fast_json.plans(np.array([p.t for p in group]), np.array([p.ref for p in group]),
                                  np.array([p.pred for p in group]),
                                  None if key[2] is None else np.array([p.glob for p in group]))
            if out is None:     # a subnormal number
                out = [flat_json.plan(p.t, p.ref, p.pred, p.glob) for p in group]
            for i, data in zip(members, out):
                records[i] = data
        for p, scene, record in zip(plans, scenes, records):
            topics = self._plan_topics.get(p.vessel)
            if topics is None:
                topics = self._plan_topics[p.vessel] = [(f"/{p.vessel}/plan", "scene"),
                                                        (f"/{p.vessel}/reference", "testbed.Reference")]
            p.topics, p.messages = topics, [scene, record]

    def log_solver(self, t: float, vessel: str, component: str, diag: Mapping[str, Any]) -> None:
        """JSON /<vessel>/solver/<component>: solve_time_ms, iterations, status, fallback,
        failed (missing keys -> null/false; further keys are passed through)."""
        if self._closed:
            return
        status = diag.get("status")
        fields = (diag.get("solve_time_ms"), diag.get("iterations"), None if status is None else str(status),
                  bool(diag.get("fallback", False)), bool(diag.get("failed", False)))
        topic = f"/{vessel}/solver/{component}"
        if _SOLVER_KEYS.issuperset(diag) and type(fields[0]) in _FLOAT_OR_NONE and type(fields[1]) in _INT_OR_NONE:
            self._queue(self._write_call, _Solver(float(t), topic, fields))
        else:                   # further keys, or values of other types: the generic path
            msg = dict(zip(_SOLVER_FIELDS, (float(t), *fields)))
            for k, v in diag.items():
                msg.setdefault(str(k), v)
            self._queue_json(topic, "testbed.SolverDiagnostics", t, msg)

    def _render_solvers(self, calls: list[_Solver]) -> None:
        """The times and solve times of the calls in one rendering; the rest of each record
        (iterations, status, flags) by flat_json.solver_tail."""
        st = [c.fields[0] for c in calls]
        heads = _records(("solve_time_ms",), np.array([c.t for c in calls]),
                         np.array([math.nan if v is None else v for v in st]).reshape(-1, 1))
        tails, topics = self._solver_tails, self._solver_topics
        if len(tails) > 4096:
            tails.clear()
        for c, h in zip(calls, heads):
            tail = tails.get(c.fields[1:])
            if tail is None:
                tail = tails[c.fields[1:]] = flat_json.solver_tail(*c.fields[1:])
            topic = topics.get(c.topic)
            if topic is None:
                topic = topics[c.topic] = [(c.topic, "testbed.SolverDiagnostics")]
            c.topics, c.messages = topic, [h[:-1] + tail]

    def log_estimate(self, t: float, vessel: str, eta, nu, position_sigma: float,
                     own_margin: float = 0.0) -> None:
        """JSON /<vessel>/estimate: the agent's navigation estimate (sensors on)."""
        if self._closed:
            return
        e = (np.asarray(eta, dtype=float).reshape(3).tolist() + np.asarray(nu, dtype=float).reshape(3).tolist()
             + [float(position_sigma), float(own_margin)])
        self._queue(self._write_call, _Flat(float(t), f"/{vessel}/estimate", "testbed.Estimate", _ESTIMATE_KEYS, e))

    def log_error(self, t: float, vessel: str, position_error, heading_error, heading_reference,
                  guidance_error) -> None:
        """JSON /<vessel>/error: the KPI terms at control instant t (testbed.TrackingError)."""
        if self._closed:
            return
        values = (position_error, heading_error, heading_reference, guidance_error)
        if all(v is None or isinstance(v, float) for v in values):
            self._queue(self._write_call, _Flat(float(t), f"/{vessel}/error", "testbed.TrackingError", _ERROR_KEYS,
                                                [math.nan if v is None else float(v) for v in values]))
        else:                   # integers (written as such) or other types: the generic path
            self._queue_json(f"/{vessel}/error", "testbed.TrackingError", t,
                             {"t": float(t), **dict(zip(_ERROR_KEYS, values))})

    def _render_flat(self, calls: list[_Flat]) -> None:
        """The calls with the same keys in one rendering."""
        groups: dict[tuple, list[_Flat]] = {}
        for c in calls:
            groups.setdefault(c.keys, []).append(c)
        for keys, group in groups.items():
            out = _records(keys, np.array([c.t for c in group]), np.array([c.values for c in group]))
            for c, data in zip(group, out):
                c.topics, c.messages = [(c.topic, c.schema)], [data]

    def log_kpis(self, t: float, kpis: Mapping[str, Any]) -> None:
        """JSON /kpis: {t, <kpi>: value, ...}."""
        if self._closed:
            return
        self._queue_json("/kpis", "testbed.Kpis", t, {"t": float(t), **{str(k): v for k, v in kpis.items()}})

    def log_event(self, t: float, level: str, name: str, message: str) -> None:
        """foxglove.Log on /events; level in debug|info|warning|error|fatal."""
        if self._closed:
            return
        try:
            lvl = _LEVELS[level.lower()]
        except KeyError:
            raise ValueError(f"unknown event level {level!r}") from None
        self._queue(self._emit, "/events", "log",
                    Log(timestamp=_stamp(t), level=lvl, name=str(name), message=str(message)).encode(),
                    sim_time_to_ns(t))

    # ---------------------------------------------------------------- lifecycle
    @property
    def closed(self) -> bool:
        return self._closed

    def flush(self) -> None:
        """Write the queued messages, close the current chunk and flush the file: all messages
        logged so far are on disk and readable even if the process dies afterwards. No-op
        when closed."""
        if not self._closed:
            self._write_queued()
            self._writer.flush()

    def close(self) -> None:
        """Write the queued messages and finish the file (summary, footer). Idempotent; never
        raises if already closed."""
        if self._closed:
            return
        try:
            self._write_queued()
        finally:
            self._closed = True
            try:
                self._writer.close()
            finally:
                for _, ch in self._channels.values():
                    try:
                        ch.close()
                    except Exception:  # noqa: BLE001 - closing channels is best effort
                        pass
                self._live = None   # the live view's channels belong to the server (closed with it)

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()


#: the Foxglove message of each protobuf kind of channel
_KIND_MESSAGE = {"tf": FrameTransform, "scene": SceneUpdate, "log": Log}
_KIND_SCHEMA = {kind: f"foxglove.{m.__name__}" for kind, m in _KIND_MESSAGE.items()}


def make_channel(context: foxglove.Context, topic: str, kind: str) -> foxglove.Channel:
    """The channel of ``topic`` in ``context``: ``kind`` is "tf" (foxglove.FrameTransform),
    "scene" (foxglove.SceneUpdate), "log" (foxglove.Log) or the name of a JSON schema in
    :data:`SCHEMAS`. The MCAP log and the live view build their channels here, so both carry
    the same topics and schemas. Every channel takes encoded messages (bytes): the Foxglove
    kinds carry the SDK's own protobuf schema, so the channel records are those of the SDK's
    typed channels (``FrameTransformChannel``, ...), and their messages are encoded by
    testbed/logs/foxglove_pb.py or the SDK's ``encode()``."""
    message = _KIND_MESSAGE.get(kind)
    if message is not None:
        return foxglove.Channel(topic, schema=message.get_schema(), message_encoding="protobuf", context=context)
    return foxglove.Channel(topic, schema=SCHEMAS[kind], context=context)


def _media_type(name: str) -> str:
    n = name.lower()
    for ext, mt in (
        (".xml", "application/xml"),
        (".mjcf", "application/xml"),
        (".yaml", "application/yaml"),
        (".yml", "application/yaml"),
        (".json", "application/json"),
        (".txt", "text/plain"),
        (".csv", "text/csv"),
    ):
        if n.endswith(ext):
            return mt
    return "application/octet-stream"


def _extruded(xy_ned: np.ndarray, height: float, kind: LinePrimitiveLineType, color) -> list[LinePrimitive]:
    """Bottom and top outline (strip or loop) plus vertical edges of an extruded NED outline.

    World z is up, so the top is at z = +height.
    """
    pose = Pose(position=Vector3(), orientation=Quaternion(w=1.0))
    bottom = _world_points(xy_ned, 0.0)
    top = _world_points(xy_ned, float(height))
    verticals = [p for pair in zip(bottom, top) for p in pair]
    c = _color(color)
    return [
        LinePrimitive(type=kind, pose=pose, thickness=0.03, points=bottom, color=c),
        LinePrimitive(type=kind, pose=pose, thickness=0.03, points=top, color=c),
        LinePrimitive(type=LinePrimitiveLineType.LineList, pose=pose, thickness=0.02, points=verticals, color=c),
    ]
