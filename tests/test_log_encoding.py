"""The run log's compact encoders write exactly the bytes of the reference paths: the JSON
records (testbed/logs/flat_json.py) those of the generic path (``_dumps``: the recursive
``_jsonable`` and ``json.dumps``), the protobuf messages (testbed/logs/foxglove_pb.py) those of
the SDK's ``encode()``, on random and edge-case values; a whole run's MCAP reads back the same
as before."""

from __future__ import annotations

import json

import numpy as np
import pytest

from testbed.logs import flat_json, foxglove_pb
from testbed.logs.run_log import SCHEMAS, _columns, _dumps

EDGE = [0.0, -0.0, 1.0, -1.5, 1e-300, 5e-324, 1.7976931348623157e308, 0.1 + 0.2, 1e16, 123456789.123,
        float("nan"), float("inf"), float("-inf")]


def _values(rng, n):
    pick = rng.random(n)
    vals = rng.normal(scale=10.0 ** rng.integers(-8, 9, n), size=n)
    edge = np.array(EDGE)[rng.integers(0, len(EDGE), n)]
    return np.where(pick < 0.2, edge, vals)


@pytest.mark.parametrize("seed", range(5))
def test_flat_records_match_the_generic_path(seed):
    rng = np.random.default_rng(seed)
    keys = ("x", "y", "psi", "u", "v", "r")
    for _ in range(300):
        t, *v = _values(rng, len(keys) + 1).tolist()
        generic = _dumps({"t": t, **dict(zip(keys, v))})
        assert (flat_json.head(t) + flat_json.tail(keys, v)).encode() == generic
        assert flat_json.numbers(t, keys, v) == generic
    assert flat_json.head(0.5) + flat_json.tail((), []) == '{"t":0.5}'
    for n in (0, 4, 6):
        u = _values(rng, n).tolist()
        assert ((flat_json.head(1.0) + flat_json.tail(flat_json.thrust_keys(n), u)).encode()
                == _dumps({"t": 1.0, **{f"u{i + 1}": x for i, x in enumerate(u)}}))
    mixed = {"position_error": None, "heading_error": np.float64(-0.5), "heading_reference": 3,
             "guidance_error": np.int64(7)}
    assert flat_json.numbers(1.25, tuple(mixed), mixed.values()) == _dumps({"t": 1.25, **mixed})
    assert flat_json.numbers(0.0, ("a",), [True]) is None          # a bool is not a number here
    assert flat_json.numbers(0.0, ("a",), ["x"]) is None


@pytest.mark.parametrize("seed", range(5))
def test_plan_matches_the_generic_path(seed):
    rng = np.random.default_rng(seed)
    for _ in range(100):
        n, m = int(rng.integers(0, 12)), int(rng.integers(0, 12))
        ref = _values(rng, 3 * n).reshape(n, 3)
        pred = _values(rng, 2 * m).reshape(m, 2)
        if rng.random() < 0.5:                                # mostly finite, as in a run
            ref, pred = np.nan_to_num(ref, posinf=1.0, neginf=-1.0), np.nan_to_num(pred)
        glob = None if rng.random() < 0.3 else rng.normal(size=(n, 3))
        t = float(rng.random() * 100)
        generic = _dumps({"t": t, "reference": _columns(ref, ("x", "y", "psi")),
                          "predicted": _columns(pred, ("x", "y")),
                          "global_reference": _columns(glob, ("x", "y", "psi"))})
        assert flat_json.plan(t, ref, pred, glob) == generic


def test_solver_record_matches_the_generic_path():
    cases = [
        (0.0, 12.3456, 5, "optimal", False, False),
        (1.5, float("nan"), None, None, True, True),
        (2.0, np.float64(0.25), np.int64(3), 'quote " and \\ and é and \n', False, True),
        (3.0, 7, 0, "", True, False),
        (4.0, None, 2, "ok", False, False),
    ]
    for t, st, it, status, fb, fl in cases:
        msg = {"t": t, "solve_time_ms": st, "iterations": it, "status": status, "fallback": fb, "failed": fl}
        assert flat_json.solver(t, st, it, status, fb, fl) == _dumps(msg)
    # anything else goes the generic way
    assert flat_json.solver(0.0, 1.0, [1], "x", False, False) is None
    assert flat_json.solver(0.0, True, 1, "x", False, False) is None
    assert flat_json.solver(0.0, 1.0, 1, "x", "", False) is None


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
    for k in range(500):
        ns = int(rng.choice([0, 5, 10**9, 946_684_800 * 10**9, int(rng.integers(0, 4 * 10**18))]))
        x, y, qz, qw = _pb_values(rng, 4)
        child = ("a", "follower1", "é")[k % 3]
        sdk = FrameTransform(timestamp=Timestamp(ns // 10**9, ns % 10**9), parent_frame_id="world",
                             child_frame_id=child, translation=Vector3(x=x, y=y, z=0.0),
                             rotation=Quaternion(x=0.0, y=0.0, z=qz, w=qw)).encode()
        ours = foxglove_pb.planar_transform(foxglove_pb.stamp(ns), foxglove_pb.transform_head("world", child),
                                            x, y, qz, qw)
        assert ours == sdk, (ns, x, y, qz, qw)


@pytest.mark.parametrize("seed", range(3))
def test_scene_lines_match_the_sdk(seed):
    from foxglove.messages import (Color, LinePrimitive, LinePrimitiveLineType, Point3, Pose, Quaternion,
                                   SceneEntity, SceneUpdate, Timestamp, Vector3)

    types = (LinePrimitiveLineType.LineStrip, LinePrimitiveLineType.LineLoop, LinePrimitiveLineType.LineList)
    rng = np.random.default_rng(seed)
    for _ in range(200):
        ns = int(rng.integers(0, 4 * 10**18))
        sdk_lines, lines, points = [], [], []
        for _ in range(int(rng.integers(0, 4))):
            n = int(rng.integers(0, 8))
            pts = np.array(_pb_values(rng, 3 * n)).reshape(n, 3)
            if rng.random() < 0.5:
                pts[:, 2] = 0.05                             # as in a plan
            thickness, invariant, kind = float(rng.choice([0.0, 2.0, 3.0])), bool(rng.random() < 0.5), int(rng.integers(3))
            color = tuple(_pb_values(rng, 4))
            sdk_lines.append(LinePrimitive(
                type=types[kind], pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)), thickness=thickness,
                scale_invariant=invariant, points=[Point3(x=a, y=b, z=c) for a, b, c in pts.tolist()],
                color=Color(r=color[0], g=color[1], b=color[2], a=color[3])))
            lines.append((foxglove_pb.line_style(thickness, invariant, color, kind), n))
            points.append(pts)
        sdk = SceneUpdate(entities=[SceneEntity(timestamp=Timestamp(ns // 10**9, ns % 10**9), frame_id="world",
                                                id="plan/a", lines=sdk_lines)]).encode()
        ours = foxglove_pb.scene_lines(foxglove_pb.stamp(ns), "world", "plan/a", lines,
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
