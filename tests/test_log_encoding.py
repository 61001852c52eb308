"""The run log's compact encoders write exactly the bytes of the reference paths: the JSON
records (testbed/logs/flat_json.py, testbed/logs/fast_json.py) those of the generic path
(``_dumps``: the recursive ``_jsonable`` and ``json.dumps``), fast_json's numbers those of
``float.__repr__``, the protobuf messages (testbed/logs/foxglove_pb.py) those of the SDK's
``encode()``, on random and edge-case values; the run log's records with odd values (integers,
None, bools, subnormal numbers, further keys) are the generic ones; a whole run's MCAP reads
back the same as before."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from testbed.logs import fast_json, flat_json, foxglove_pb
from testbed.logs.run_log import SCHEMAS, _columns, _dumps

EDGE = [0.0, -0.0, 1.0, -1.5, 1e-300, 5e-324, 1.7976931348623157e308, 0.1 + 0.2, 1e16, 123456789.123,
        float("nan"), float("inf"), float("-inf")]


def _values(rng, n, subnormal=True):
    pick = rng.random(n)
    vals = rng.normal(scale=10.0 ** rng.integers(-8, 9, n), size=n)
    edge = np.array(EDGE if subnormal else [e for e in EDGE if e != 5e-324])[rng.integers(0, len(EDGE) - 1, n)]
    return np.where(pick < 0.2, edge, vals)


def test_numbers_are_float_repr():
    """fast_json's numbers: float.__repr__ on random doubles (all bit patterns), decimal
    magnitudes, integers, and at the edges of the notations and the exponent range."""
    rng = np.random.default_rng(0)
    bits = rng.integers(0, 2**63, 300_000, dtype=np.int64).astype(np.uint64)
    bits |= rng.integers(0, 2, bits.size).astype(np.uint64) << np.uint64(63)
    v = bits.view(np.float64)
    edges = [2.0 ** k for k in range(-1022, 1024)] + [10.0 ** k for k in range(-307, 309)]
    edges += [float(f"{m}e{k}") for k in range(-308, 308, 3) for m in ("1", "9.999999999999999", "1.0000000000000002",
                                                                      "5", "2.5", "1.2345678901234567")]
    edges += [1e16, 9999999999999998.0, 1e15 + 0.5, 1e-4, 1e-5, 0.00011, 2.2250738585072014e-308,
              1.7976931348623157e308, 9007199254740993.0, 4503599627370496.5, 0.1, 0.2, 0.3, 22.0]
    v = np.concatenate([v, edges, rng.normal(size=50_000) * 10.0 ** rng.integers(-20, 20, 50_000),
                        rng.integers(-2**53, 2**53, 20_000).astype(float), [0.0, -0.0]])
    v = np.concatenate([v, -v])
    v = v[np.isfinite(v) & ((np.abs(v) >= 2.2250738585072014e-308) | (v == 0))]     # subnormals: Python's
    got = fast_json.render(fast_json.Template(["", 1, ""]), v.reshape(-1, 1))
    assert got == [repr(x).encode() for x in v.tolist()]
    tpl = fast_json.Template(["[", 3, "]"])
    assert fast_json.render(tpl, np.array([[np.nan, np.inf, -np.inf]])) == [b"[null,null,null]"]
    assert fast_json.render(tpl, np.array([[1.0, 5e-324, 2.0]])) is None


@pytest.mark.parametrize("seed", range(5))
def test_flat_records_match_the_generic_path(seed):
    rng = np.random.default_rng(seed)
    keys = ("x", "y", "psi", "u", "v", "r")
    rows, times = [], []
    for _ in range(300):
        t, *v = _values(rng, len(keys) + 1, subnormal=False).tolist()
        generic = _dumps({"t": t, **dict(zip(keys, v))})
        assert (flat_json.head(t) + flat_json.tail(keys, v)).encode() == generic
        rows.append(v)
        times.append(t)
    assert fast_json.records(keys, np.array(times), np.array(rows)) == [
        _dumps({"t": t, **dict(zip(keys, v))}) for t, v in zip(times, rows)]
    assert fast_json.records(keys, 2.5, np.array(rows[:3])) == [_dumps({"t": 2.5, **dict(zip(keys, v))})
                                                                for v in rows[:3]]
    assert fast_json.records(keys, 1.0, np.zeros((0, len(keys)))) == []
    assert flat_json.head(0.5) + flat_json.tail((), []) == '{"t":0.5}'
    for n in (0, 4, 6):
        u = _values(rng, n).tolist()
        assert ((flat_json.head(1.0) + flat_json.tail(flat_json.thrust_keys(n), u)).encode()
                == _dumps({"t": 1.0, **{f"u{i + 1}": x for i, x in enumerate(u)}}))


@pytest.mark.parametrize("seed", range(5))
def test_plan_matches_the_generic_path(seed):
    rng = np.random.default_rng(seed)
    for _ in range(60):
        n, m, p = int(rng.integers(0, 12)), int(rng.integers(0, 12)), int(rng.integers(1, 4))
        with_glob = rng.random() < 0.7
        batch = []
        for _ in range(p):
            ref = _values(rng, 3 * n, subnormal=False).reshape(n, 3)
            pred = _values(rng, 2 * m, subnormal=False).reshape(m, 2)
            if rng.random() < 0.5:                                # mostly finite, as in a run
                ref, pred = np.nan_to_num(ref, posinf=1.0, neginf=-1.0), np.nan_to_num(pred)
            glob = rng.normal(size=(n, 3)) if with_glob else None
            t = float(rng.random() * 100)
            generic = _dumps({"t": t, "reference": _columns(ref, ("x", "y", "psi")),
                              "predicted": _columns(pred, ("x", "y")),
                              "global_reference": _columns(glob, ("x", "y", "psi"))})
            assert flat_json.plan(t, ref, pred, glob) == generic
            batch.append((t, ref, pred, glob, generic))
        t, ref, pred, glob, generic = zip(*batch)
        assert fast_json.plans(np.array(t), np.array(ref), np.array(pred),
                               np.array(glob) if with_glob else None) == list(generic)


def test_odd_values_take_the_generic_path(tmp_path):
    """Records with integers, None, bools, numpy scalars, subnormal numbers or further keys
    are what the generic path writes."""
    from mcap.reader import make_reader

    from testbed.logs.run_log import RunLog

    solver = [
        {"solve_time_ms": 12.3456, "iterations": 5, "status": "optimal", "fallback": False, "failed": False},
        {"solve_time_ms": float("nan"), "iterations": None, "status": None, "fallback": True, "failed": True},
        {"solve_time_ms": np.float64(0.25), "iterations": np.int64(3), "status": 'quote " and \\ and é and \n'},
        {"solve_time_ms": 7, "iterations": 0, "status": "", "fallback": "hold"},
        {"solve_time_ms": None, "iterations": 2.0, "status": 3},
        {"solve_time_ms": 1.0, "iterations": True, "status": "x"},
        {"solve_time_ms": 5e-324, "iterations": [1], "status": "x", "failed": 1},
        {"solve_time_ms": 5e-324, "iterations": 1, "status": "x"},
        {"solve_time_ms": 1.0, "iterations": 1, "status": "x", "extra": np.arange(2)},
        {},
    ]
    errors = [(None, None, None, 0.5), (0.1, -0.2, 3, np.float64(1.5)), (5e-324, 1.0, 2.0, 3.0), (True, 1.0, 2.0, 3.0)]
    expected = []
    with RunLog(tmp_path / "odd.mcap", metadata={}) as log:
        for k, diag in enumerate(solver):
            log.log_solver(0.5 * k, "a", "mpc", diag)
            msg = {"t": 0.5 * k, "solve_time_ms": diag.get("solve_time_ms"), "iterations": diag.get("iterations"),
                   "status": None if diag.get("status") is None else str(diag["status"]),
                   "fallback": bool(diag.get("fallback", False)), "failed": bool(diag.get("failed", False))}
            expected.append(_dumps({**msg, **{k2: v for k2, v in diag.items() if k2 not in msg}}))
        for k, e in enumerate(errors):
            log.log_error(0.5 * k, "a", *e)
            expected.append(_dumps({"t": 0.5 * k, **dict(zip(("position_error", "heading_error", "heading_reference",
                                                            "guidance_error"), e))}))
        sub = np.array([[5e-324, 1.0, 0.0], [1.0, 2.0, 0.0]])
        log.log_plan(9.0, "a", sub, sub[:, :2], None)
        expected.append(_dumps({"t": 9.0, "reference": _columns(sub, ("x", "y", "psi")),
                                "predicted": _columns(sub[:, :2], ("x", "y")), "global_reference": None}))
        log.log_step(9.5, {"a": {"eta": [5e-324, 1.0, 0.5], "nu": [0, 0, 0], "u": [5e-324, 1, 2, 3]},
                           "b": {"eta": [1.0, 2.0, 0.5], "nu": [0.1, 0, 0], "u": [1.0, 2.0, 3.0],
                                 "u_applied": np.float64(2.0)}})
        expected += [_dumps({"t": 9.5, "x": 5e-324, "y": 1.0, "psi": 0.5, "u": 0.0, "v": 0.0, "r": 0.0}),
                     _dumps({"t": 9.5, "u1": 5e-324, "u2": 1.0, "u3": 2.0, "u4": 3.0}),
                     _dumps({"t": 9.5, "x": 1.0, "y": 2.0, "psi": 0.5, "u": 0.1, "v": 0.0, "r": 0.0}),
                     _dumps({"t": 9.5, "u1": 1.0, "u2": 2.0, "u3": 3.0}),
                     _dumps({"t": 9.5, "u1": 2.0})]
    with open(tmp_path / "odd.mcap", "rb") as fh:
        got = [m.data for s, _, m in make_reader(fh).iter_messages(log_time_order=False)
               if s.encoding == "jsonschema"]
    assert got == expected


def test_every_json_message_of_a_run_is_what_the_generic_path_writes(short_runs):
    """S1 and E2 (estimates, produced thrust): each JSON message's bytes are the generic
    encoding of its own decoded content, and it has its schema's required keys."""
    from mcap.reader import make_reader

    seen = set()
    for name, folder in short_runs.items():
        with open(folder / "run.mcap", "rb") as fh:
            for schema, channel, message in make_reader(fh).iter_messages():
                if schema.encoding != "jsonschema":
                    continue
                doc = json.loads(message.data)
                assert _dumps(doc) == message.data, channel.topic
                req = json.loads(schema.data)["required"]
                assert set(req) <= set(doc), channel.topic
                seen.add(schema.name)
    assert {"testbed.VesselState", "testbed.Thrust", "testbed.ThrustApplied", "testbed.Reference",
            "testbed.SolverDiagnostics", "testbed.TrackingError", "testbed.Estimate"} <= seen


def _pb_values(rng, n):
    return [float(x) for x in _values(rng, n)]


@pytest.mark.parametrize("seed", range(3))
def test_transforms_match_the_sdk(seed):
    from foxglove.messages import FrameTransform, Quaternion, Timestamp, Vector3

    rng = np.random.default_rng(seed)
    for _ in range(100):
        records, pairs = int(rng.integers(1, 5)), int(rng.integers(1, 5))
        log_times = [int(rng.choice([0, 5, 10**9, 946_684_800 * 10**9, int(rng.integers(0, 4 * 10**18))]))
                     for _ in range(records)]
        children = [("a", "follower1", "é")[int(rng.integers(3))] for _ in range(pairs)]
        values = np.array(_pb_values(rng, 4 * records * pairs)).reshape(records, pairs, 4)
        ours = foxglove_pb.planar_transforms(log_times, [foxglove_pb.transform_head("world", c) for c in children],
                                             values)
        sdk = [FrameTransform(timestamp=Timestamp(ns // 10**9, ns % 10**9), parent_frame_id="world",
                              child_frame_id=c, translation=Vector3(x=x, y=y, z=0.0),
                              rotation=Quaternion(x=0.0, y=0.0, z=qz, w=qw)).encode()
               for ns, row in zip(log_times, values.tolist()) for c, (x, y, qz, qw) in zip(children, row)]
        assert ours == sdk


@pytest.mark.parametrize("seed", range(3))
def test_scenes_of_lines_match_the_sdk(seed):
    from foxglove.messages import (Color, LinePrimitive, LinePrimitiveLineType, Point3, Pose, Quaternion,
                                   SceneEntity, SceneUpdate, Timestamp, Vector3)

    types = (LinePrimitiveLineType.LineStrip, LinePrimitiveLineType.LineLoop, LinePrimitiveLineType.LineList)
    rng = np.random.default_rng(seed)
    for _ in range(60):
        stamps, ids, lines, points, sdk = [], [], [], [], []
        for e in range(int(rng.integers(1, 4))):
            ns = int(rng.integers(0, 4 * 10**18))
            sdk_lines, entity_lines = [], []
            for _ in range(int(rng.integers(0, 4))):
                n = int(rng.integers(0, 8))
                pts = np.array(_pb_values(rng, 3 * n)).reshape(n, 3)
                if rng.random() < 0.5:
                    pts[:, 2] = 0.05                             # as in a plan
                thickness = float(rng.choice([0.0, 2.0, 3.0]))
                invariant, kind = bool(rng.random() < 0.5), int(rng.integers(3))
                color = tuple(_pb_values(rng, 4))
                sdk_lines.append(LinePrimitive(
                    type=types[kind], pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)),
                    thickness=thickness, scale_invariant=invariant,
                    points=[Point3(x=a, y=b, z=c) for a, b, c in pts.tolist()],
                    color=Color(r=color[0], g=color[1], b=color[2], a=color[3])))
                entity_lines.append((foxglove_pb.line_style(thickness, invariant, color, kind), n))
                points.append(pts)
            stamps.append(foxglove_pb.stamp(ns))
            ids.append(f"plan/v{e}")
            lines.append(entity_lines)
            sdk.append(SceneUpdate(entities=[SceneEntity(timestamp=Timestamp(ns // 10**9, ns % 10**9),
                                                         frame_id="world", id=ids[-1], lines=sdk_lines)]).encode())
        ours = foxglove_pb.scenes_of_lines(stamps, "world", ids, lines,
                                           np.concatenate(points) if points else np.zeros((0, 3)))
        assert ours == sdk


def test_logged_transforms_are_the_frames_conversion(tmp_path):
    """/tf of a log: the pose of frames.ned_to_world_pose and the quaternion of
    frames.yaw_quaternion_world, exactly, for many headings at once."""
    from mcap.reader import make_reader

    from testbed.logs.log_reader import decode_frame_transform
    from testbed.logs.run_log import RunLog
    from testbed.plant import frames

    rng = np.random.default_rng(0)
    eta = np.column_stack([rng.normal(scale=50, size=(40, 2)), rng.uniform(-20, 20, 40)])
    eta[0] = (0.0, -0.0, 0.0)
    with RunLog(tmp_path / "tf.mcap", metadata={}) as log:
        for k in range(0, 40, 4):
            log.log_step(k * 0.1, {f"v{i}": {"eta": eta[k + i], "nu": [0.0, 0.0, 0.0], "u": None} for i in range(4)})
    with open(tmp_path / "tf.mcap", "rb") as fh:
        got = [decode_frame_transform(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/tf"])]
    assert len(got) == 40
    for e, tf in zip(eta, got):
        X, Y, theta = frames.ned_to_world_pose(e)
        q = frames.yaw_quaternion_world(theta)
        assert tf["translation"] == (X, Y, 0.0)
        assert tf["rotation"] == (0.0, 0.0, q[3], q[0])
