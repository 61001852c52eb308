"""RunLog (foxglove-sdk MCAP writer) and read_run (mcap reader) round trip."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader

from testbed.logs.log_reader import decode_frame_transform, read_run
from testbed.logs.run_log import LOG_EPOCH_NS, SCHEMAS, RunLog, sim_time_to_ns

REPO = Path(__file__).resolve().parents[1]
VESSELS = ("rb1", "rb2")
HULL = (0.9, 0.45, 0.3)
DT = 0.1
N_STEPS = 300  # 30 s at 10 Hz
METADATA = {
    "scenario_yaml": "name: two_boats\nvessels: [rb1, rb2]\n",
    "seed": "42",
    "git_commit": "0123456789abcdef",
    "mujoco": "4.0.0",
}
MODEL_XML = b'<mujoco model="roboat"><worldbody/></mujoco>\n'
EVENTS = [
    (1.0, "info", "start", "run started"),
    (5.3, "warning", "fallback", "rb1 mpc fell back to the previous solution"),
    (12.7, "error", "contact", "rb2 hit the east wall"),
]


def _state(k: int, i: int) -> dict:
    t = k * DT
    return {
        "eta": np.array([3.0 * math.sin(0.37 * t + i) + 1 / 3, 2.0 * math.cos(0.21 * t) - i / 7, 0.1 * t - math.pi]),
        "nu": np.array([0.2 + 0.01 * math.sin(t), 1e-3 * math.cos(3 * t + i), -0.05 * math.sin(t / 3)]),
        "u": np.array([1.5, -0.25, math.sqrt(2) * i, t / 17]),
    }


def _write_run(path: Path, n_steps: int = N_STEPS) -> None:
    walls = [np.array([[-5.0, -5.0], [15.0, -5.0], [15.0, 10.0]]), np.array([[-5.0, 10.0], [15.0, 10.0]])]
    obstacles = [np.array([[4.0, 1.0], [5.0, 1.0], [5.0, 2.0], [4.0, 2.0], [4.0, 1.0]])]
    with RunLog(path, metadata=METADATA, attachments={"model.xml": MODEL_XML}) as log:
        log.static_scene(walls, obstacles, {v: HULL for v in VESSELS})
        events = list(EVENTS)
        for k in range(n_steps):
            t = k * DT
            log.log_step(t, {v: _state(k, i) for i, v in enumerate(VESSELS)})
            for i, v in enumerate(VESSELS):
                s = np.linspace(0.0, 2.0, 11)
                ref = np.stack([t + s, s * i, np.full_like(s, 0.1)], axis=1)
                log.log_plan(t, v, ref, ref[:, :2] + 0.01, ref if i == 0 else None)
                log.log_solver(
                    t, v, "mpc",
                    {"solve_time_ms": 1.25 + k % 3, "iterations": 7 + k % 5, "status": "solved",
                     "fallback": False, "failed": False},
                )
            while events and events[0][0] <= t + 1e-9:
                log.log_event(*events.pop(0))
            if k % 10 == 0:
                log.log_kpis(t, {"formation_error_m": 0.1 * k, "collisions": 0, "ok": True})
                log.flush()


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("runlog") / "run.mcap"
    _write_run(path)
    return path


def test_channels_and_schemas(run_file):
    rec = read_run(run_file)
    assert rec.complete and rec.error is None
    expected = {
        "/tf": "foxglove.FrameTransform",
        "/scene/map": "foxglove.SceneUpdate",
        "/events": "foxglove.Log",
        "/kpis": "testbed.Kpis",
    }
    for v in VESSELS:
        expected |= {
            f"/{v}/state": "testbed.VesselState",
            f"/{v}/thrust": "testbed.Thrust",
            f"/{v}/plan": "foxglove.SceneUpdate",
            f"/{v}/reference": "testbed.Reference",
            f"/{v}/solver/mpc": "testbed.SolverDiagnostics",
        }
    assert rec.schema_names == expected
    for c in rec.channels:
        if c.schema_name.startswith("testbed."):
            assert (c.message_encoding, c.schema_encoding) == ("json", "jsonschema")
            schema = json.loads(rec.schemas[c.schema_name])
            assert schema == SCHEMAS[c.schema_name]
            assert schema["type"] == "object"
            assert all("description" in p for p in schema["properties"].values())
        else:
            assert (c.message_encoding, c.schema_encoding) == ("protobuf", "protobuf")

    counts = rec.message_counts
    assert counts["/tf"] == N_STEPS * len(VESSELS)
    assert counts["/scene/map"] == 1
    assert counts["/events"] == len(EVENTS)
    assert counts["/kpis"] == N_STEPS // 10
    for v in VESSELS:
        for suffix in ("state", "thrust", "plan", "reference", "solver/mpc"):
            assert counts[f"/{v}/{suffix}"] == N_STEPS


def test_values_round_trip(run_file):
    rec = read_run(run_file)
    assert rec.metadata == METADATA
    assert rec.attachments == {"model.xml": MODEL_XML}
    assert rec.attachment_media_types == {"model.xml": "application/xml"}
    t = np.arange(N_STEPS) * DT
    for i, v in enumerate(VESSELS):
        st = rec.states[v]
        want = [_state(k, i) for k in range(N_STEPS)]
        np.testing.assert_allclose(st["t"], t, rtol=0, atol=1e-12)
        for j, key in enumerate(("x", "y", "psi")):
            np.testing.assert_allclose(st[key], [w["eta"][j] for w in want], rtol=0, atol=1e-12)
        for j, key in enumerate(("u", "v", "r")):
            np.testing.assert_allclose(st[key], [w["nu"][j] for w in want], rtol=0, atol=1e-12)
        np.testing.assert_allclose(rec.thrust[v]["u"], [w["u"] for w in want], rtol=0, atol=1e-12)
        np.testing.assert_allclose(rec.thrust[v]["t"], t, rtol=0, atol=1e-12)
        # transforms: world (NWU) = NED with y and psi negated
        tf = rec.transforms[v]
        np.testing.assert_allclose(tf["t"], t, atol=1e-12)
        np.testing.assert_allclose(tf["translation"][:, 0], st["x"], atol=1e-12)
        np.testing.assert_allclose(tf["translation"][:, 1], -st["y"], atol=1e-12)
        yaw = 2 * np.arctan2(tf["rotation"][:, 2], tf["rotation"][:, 3])
        np.testing.assert_allclose(np.cos(yaw), np.cos(-st["psi"]), atol=1e-12)
        np.testing.assert_allclose(np.sin(yaw), np.sin(-st["psi"]), atol=1e-12)
        ref = rec.json_messages[f"/{v}/reference"][5]
        assert ref["t"] == pytest.approx(0.5, abs=1e-12)
        np.testing.assert_allclose(ref["reference"]["x"], 0.5 + np.linspace(0, 2, 11), atol=1e-12)
        assert (ref["global_reference"] is None) == (i == 1)
        diag = rec.json_messages[f"/{v}/solver/mpc"][4]
        assert diag == {"t": 0.4, "solve_time_ms": 2.25, "iterations": 11, "status": "solved",
                        "fallback": False, "failed": False}
    assert [(e.t, e.level, e.name, e.message) for e in rec.events] == EVENTS
    assert rec.json_messages["/kpis"][3] == {"t": 3.0, "formation_error_m": 3.0, "collisions": 0, "ok": True}


def test_standard_mcap_reader_agrees(run_file):
    """The finished file is indexed: the seeking reader (summary, CRCs) sees the same data."""
    with open(run_file, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary.statistics.message_count == sum(read_run(run_file).message_counts.values())
        assert summary.statistics.message_start_time == LOG_EPOCH_NS
        assert summary.statistics.message_end_time == sim_time_to_ns((N_STEPS - 1) * DT)
        log_times = [m.log_time for _, _, m in reader.iter_messages(topics=["/rb1/state"])]
        assert log_times == [sim_time_to_ns(k * DT) for k in range(N_STEPS)]
        assert {m.name: m.metadata for m in reader.iter_metadata()} == {"run": METADATA}
        assert [(a.name, a.data) for a in reader.iter_attachments()] == [("model.xml", MODEL_XML)]


def test_frame_check(tmp_path):
    path = tmp_path / "frame.mcap"
    with RunLog(path, metadata={"seed": "0"}) as log:
        log.log_step(2.5, {"a": {"eta": [10.0, 5.0, math.pi / 2], "nu": [0, 0, 0], "u": [0, 0, 0, 0]}})
    with open(path, "rb") as f:
        [(schema, channel, msg)] = list(make_reader(f).iter_messages(topics=["/tf"]))
    assert schema.name == "foxglove.FrameTransform"
    tf = decode_frame_transform(msg.data)
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "a")
    assert tf["timestamp_ns"] == msg.log_time == LOG_EPOCH_NS + 2_500_000_000
    np.testing.assert_allclose(tf["translation"], (10.0, -5.0, 0.0), atol=1e-12)
    # -pi/2 about +z: (x, y, z, w) = (0, 0, -sin(pi/4), cos(pi/4))
    np.testing.assert_allclose(tf["rotation"], (0, 0, -math.sqrt(0.5), math.sqrt(0.5)), atol=1e-12)


def test_flushed_file_readable_while_open(tmp_path):
    path, copy = tmp_path / "open.mcap", tmp_path / "copy.mcap"
    log = RunLog(path, metadata={"seed": "1"}, attachments={"model.xml": MODEL_XML})
    for k in range(25):
        log.log_step(k * DT, {"a": _state(k, 0)})
    log.log_event(2.4, "info", "x", "y")
    log.flush()
    shutil.copyfile(path, copy)
    for k in range(25, 30):  # not flushed
        log.log_step(k * DT, {"a": _state(k, 0)})
    rec = read_run(copy)
    assert not rec.complete and rec.error
    np.testing.assert_allclose(rec.states["a"]["t"], np.arange(25) * DT, atol=1e-12)
    assert rec.message_counts["/tf"] == 25 and len(rec.events) == 1
    assert rec.metadata == {"seed": "1"} and rec.attachments == {"model.xml": MODEL_XML}
    # mcap's non-seeking reader sees the same messages, then raises at the missing footer
    # (make_reader on a seekable file needs the footer and fails before the first message;
    # log_time_order=True would sort, i.e. buffer everything, and so also yield nothing)
    got = []
    with open(copy, "rb") as f:
        with pytest.raises(EndOfFile, match="^$"):      # mcap raises EndOfFile, no message
            for _, channel, msg in NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False):
                got.append(channel.topic)
    assert got.count("/a/state") == 25
    log.close()
    log.close()  # idempotent
    log.flush()  # no-op when closed
    log.log_step(3.0, {"a": _state(30, 0)})  # no-op after close
    log.log_event(3.0, "info", "late", "")
    rec = read_run(path)
    assert rec.complete and rec.message_counts["/tf"] == 30 and len(rec.events) == 1


_KILLED_WRITER = textwrap.dedent(
    """
    import math, os, signal, sys
    import numpy as np
    from testbed.logs.run_log import RunLog
    log = RunLog(sys.argv[1], metadata={"seed": "7"}, attachments={"model.xml": b"<mujoco/>"})
    log.static_scene([np.array([[0.0, 0.0], [10.0, 0.0]])], [], {"a": (0.9, 0.45, 0.3), "b": (0.9, 0.45, 0.3)})
    for k in range(200):  # 20 s at 10 Hz
        t = k * 0.1
        log.log_step(t, {v: {"eta": [t, i, 0.1 * t], "nu": [1.0, 0.0, 0.0], "u": [1.0, 1.0, 0.0, 0.0]}
                         for i, v in enumerate("ab")})
        log.log_plan(t, "a", np.random.rand(30, 3), np.random.rand(30, 2), None)
        log.log_solver(t, "a", "mpc", {"solve_time_ms": 1.0, "iterations": 3, "status": "ok"})
        if k % 10 == 0:  # once per simulated second
            log.flush()
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def test_sigkill_after_flush(tmp_path):
    path = tmp_path / "killed.mcap"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", _KILLED_WRITER, str(path)], env=env, timeout=60,
                          capture_output=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    rec = read_run(path)
    assert not rec.complete and rec.error
    assert rec.metadata == {"seed": "7"} and rec.attachments == {"model.xml": b"<mujoco/>"}
    for i, v in enumerate("ab"):
        t = rec.states[v]["t"]
        assert t.max() >= 19.0 - 1e-9
        n = len(t)
        np.testing.assert_allclose(t, np.arange(n) * 0.1, atol=1e-12)  # a gap-free prefix
        np.testing.assert_allclose(rec.states[v]["x"], np.arange(n) * 0.1, atol=1e-12)
        np.testing.assert_allclose(rec.states[v]["y"], i)
    assert rec.message_counts["/a/reference"] >= 191


def test_two_logs_in_one_process(tmp_path):
    a = RunLog(tmp_path / "a.mcap", metadata={"run": "a"})
    b = RunLog(tmp_path / "b.mcap", metadata={"run": "b"})
    for k in range(10):
        a.log_step(k * DT, {"va": _state(k, 0)})
        b.log_step(k * DT, {"vb": _state(k, 1)})
    b.log_event(0.5, "warning", "only-b", "")
    a.close()
    b.close()
    ra, rb = read_run(tmp_path / "a.mcap"), read_run(tmp_path / "b.mcap")
    assert list(ra.states) == ["va"] and list(rb.states) == ["vb"]
    assert ra.metadata == {"run": "a"} and rb.metadata == {"run": "b"}
    assert ra.message_counts["/tf"] == rb.message_counts["/tf"] == 10
    assert rb.message_counts["/events"] == 1
    assert "/events" not in ra.topics  # a channel is written with its first message


def test_reruns_are_byte_identical_and_nan_is_null(tmp_path):
    def write(p):
        with RunLog(p, metadata={"seed": "3"}, attachments={"model.xml": MODEL_XML}) as log:
            for k in range(20):
                s = _state(k, 0)
                if k == 5:
                    s["nu"] = np.array([np.nan, 0.0, np.inf])
                log.log_step(k * DT, {"a": s})
                log.log_kpis(k * DT, {"err_m": np.float32(0.5), "vec": np.arange(3)})
                if k % 10 == 0:
                    log.flush()

    write(tmp_path / "1.mcap")
    write(tmp_path / "2.mcap")
    assert (tmp_path / "1.mcap").read_bytes() == (tmp_path / "2.mcap").read_bytes()
    rec = read_run(tmp_path / "1.mcap")
    assert np.isnan(rec.states["a"]["u"][5]) and np.isnan(rec.states["a"]["r"][5])
    assert rec.json_messages["/kpis"][0] == {"t": 0.0, "err_m": 0.5, "vec": [0, 1, 2]}


def test_bad_input(tmp_path):
    with pytest.raises(TypeError, match="metadata keys and values must be str"):
        RunLog(tmp_path / "x.mcap", metadata={"seed": 1})  # type: ignore[dict-item]
    with RunLog(tmp_path / "y.mcap", metadata={}) as log:
        with pytest.raises(ValueError, match="unknown event level 'loud'"):
            log.log_event(0.0, "loud", "n", "m")
    (tmp_path / "z.mcap").write_bytes(b"not an mcap file")
    with pytest.raises(ValueError, match=r"z\.mcap: not an MCAP file \(bad magic\)"):
        read_run(tmp_path / "z.mcap")
    (tmp_path / "e.mcap").write_bytes(b"")
    with pytest.raises(ValueError, match=r"e\.mcap: empty file"):
        read_run(tmp_path / "e.mcap")
    with pytest.raises(ValueError, match=r"nope\.mcap: no such file"):
        read_run(tmp_path / "nope.mcap")


def test_truncated_anywhere_reads_a_prefix(run_file, tmp_path):
    """Cut the finished file at arbitrary offsets: read_run never raises and returns a gap-free
    prefix of the states, with everything before the last complete chunk."""
    data = run_file.read_bytes()
    full = read_run(run_file).states["rb1"]["t"]
    cut = tmp_path / "cut.mcap"
    previous = 0
    for offset in np.linspace(8, len(data) - 1, 40).astype(int):
        cut.write_bytes(data[:offset])
        rec = read_run(cut)
        assert not rec.complete and rec.error
        t = rec.states.get("rb1", {"t": np.array([])})["t"]
        np.testing.assert_array_equal(t, full[: len(t)])
        assert len(t) >= previous  # monotone in the cut position
        previous = len(t)
    assert previous >= len(full) - 10  # the last cut loses at most the last (1 s) chunk


def _check_foxglove_json_schema(schema: dict, path: str = "") -> None:
    """The rules of Foxglove's JSON-schema -> datatypes parser (mcap-support parseJsonSchema):
    objects need "properties"; each property has one type among boolean/string/number/integer/
    object/array (no lists, no "null"); arrays have "items" of such a type."""
    assert schema.get("type") == "object", path
    assert isinstance(schema.get("properties"), dict), path
    for name, prop in schema["properties"].items():
        where = f"{path}.{name}"
        assert isinstance(prop.get("type"), str), where
        assert prop["type"] in {"boolean", "string", "number", "integer", "object", "array"}, where
        assert prop.get("description"), where  # units live in the description
        if prop["type"] == "object":
            _check_foxglove_json_schema(prop, where)
        elif prop["type"] == "array":
            item = prop["items"]
            assert item.get("type") in {"boolean", "string", "number", "integer", "object"}, where
            if item["type"] == "object":
                _check_foxglove_json_schema(item, where + "[]")


@pytest.mark.parametrize("name", sorted(SCHEMAS))
def test_json_schemas_foxglove_compatible(name):
    schema = SCHEMAS[name]
    assert schema["title"] == name
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    _check_foxglove_json_schema(schema, name)
