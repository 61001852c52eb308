"""Live view (testbed/logs/live.py): `testbed run --live` streams the run over foxglove-sdk's
WebSocket server, checked with a real WebSocket client speaking the Foxglove WebSocket
protocol (JSON control messages, binary message frames).

foxglove-sdk 0.30 negotiates the protocol under its current subprotocol name
``foxglove.sdk.v1`` and refuses the older name ``foxglove.websocket.v1`` (HTTP 400); the
wire format is the same. The client offers both, as a client that speaks either would.
"""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from websockets.sync.client import connect

from testbed.logs.log_reader import read_run
from testbed.logs.run_log import SCHEMAS

ROOT = Path(__file__).resolve().parents[1]
SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
TIMING_KEYS = {"wall_time_s", "real_time_factor"}      # wall-clock measurements, not results
SOLVER_TIMING = {"median_ms", "p99_ms", "max_ms", "total_ms"}
_PY_TYPES = {"number": (int, float), "integer": (int,), "string": (str,), "boolean": (bool,),
             "array": (list,), "object": (dict,)}


def _testbed(*args, **kw):
    return [sys.executable, "-m", "testbed", *args]


def _conforms(msg: dict, schema: dict) -> list[str]:
    """What in ``msg`` does not match the JSON schema's required keys and property types
    (the subset of JSON Schema the testbed's schemas use)."""
    bad = [f"missing {k}" for k in schema.get("required", []) if k not in msg]
    for k, v in msg.items():
        prop = schema.get("properties", {}).get(k)
        if prop is None or "type" not in prop:
            continue
        types = _PY_TYPES[prop["type"]]
        if isinstance(v, bool) and prop["type"] in ("number", "integer"):
            bad.append(f"{k}: bool for {prop['type']}")
        elif not isinstance(v, types):
            bad.append(f"{k}: {type(v).__name__} for {prop['type']}")
    return bad


def _without_timing(kpis: dict) -> dict:
    out = {k: v for k, v in kpis.items() if k not in TIMING_KEYS}
    out["solver"] = {c: {k: v for k, v in s.items() if k not in SOLVER_TIMING} for c, s in kpis["solver"].items()}
    return out


def _listening_addresses(pid: int, port: int) -> set[str]:
    import psutil

    return {c.laddr.ip for c in psutil.Process(pid).net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN and c.laddr.port == port}


@pytest.fixture(scope="module")
def live_session(tmp_path_factory):
    """`testbed run S1 --live --pace 0 --set timing.duration=20` (on a free port) and a
    Foxglove WebSocket client subscribed to /leader/state; returns what it saw."""
    out = tmp_path_factory.mktemp("live")
    proc = subprocess.Popen(_testbed("run", "S1", "--live", "--pace", "0", "--port", "0",
                                     "--set", "timing.duration=20", "--out", str(out / "run")),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = {"advertised": {}, "messages": [], "subprotocol": None, "listening": set(), "server_info": None}
    try:
        line = proc.stdout.readline()
        m = re.search(r"ws://([0-9.]+):(\d+)", line)
        assert m, (line, proc.stderr.read() if proc.poll() is not None else "")
        url, port = m.group(0), int(m.group(2))
        seen["listening"] = _listening_addresses(proc.pid, port)
        sub_id = 11
        with connect(url, subprotocols=SUBPROTOCOLS, open_timeout=30, max_size=None) as ws:
            seen["subprotocol"] = ws.subprotocol
            subscribed = None
            try:
                while True:
                    frame = ws.recv(timeout=60)
                    if isinstance(frame, str):
                        msg = json.loads(frame)
                        if msg["op"] == "serverInfo":
                            seen["server_info"] = msg
                        elif msg["op"] == "advertise":
                            for ch in msg["channels"]:
                                seen["advertised"][ch["topic"]] = ch
                                if ch["topic"] == "/leader/state" and subscribed is None:
                                    subscribed = ch["id"]
                                    ws.send(json.dumps({"op": "subscribe",
                                                        "subscriptions": [{"id": sub_id, "channelId": ch["id"]}]}))
                    elif frame[0] == 0x01:          # message data: opcode, subscription id, timestamp, payload
                        sid, ts = struct.unpack_from("<IQ", frame, 1)
                        assert sid == sub_id
                        seen["messages"].append((ts, frame[13:]))
            except Exception as exc:      # the server closes the connection when the run ends
                seen["end"] = type(exc).__name__
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr
    seen["out"] = out
    return seen


def test_live_stream_decodes_against_the_advertised_schema(live_session):
    s = live_session
    assert s["subprotocol"] in SUBPROTOCOLS
    assert "time" in s["server_info"]["capabilities"]
    ch = s["advertised"]["/leader/state"]
    assert (ch["encoding"], ch["schemaName"], ch["schemaEncoding"]) == ("json", "testbed.VesselState", "jsonschema")
    schema = json.loads(ch["schema"])
    assert schema == SCHEMAS["testbed.VesselState"]
    msgs = [json.loads(p) for _, p in s["messages"]]
    assert len(msgs) >= 50
    for m in msgs:
        assert not _conforms(m, schema), (m, _conforms(m, schema))
    ts = [t for t, _ in s["messages"]]
    assert ts == sorted(ts)
    # the same messages as the MCAP's, in order
    rec = read_run(s["out"] / "run" / "run.mcap")
    logged = rec.json_messages["/leader/state"]
    k = [m["t"] for m in logged].index(msgs[0]["t"])
    assert msgs == logged[k:k + len(msgs)]


def test_live_topics_and_schemas_are_the_mcaps(live_session):
    rec = read_run(live_session["out"] / "run" / "run.mcap")
    adv = live_session["advertised"]
    assert set(adv) == set(rec.topics)
    for topic, ch in adv.items():
        assert ch["schemaName"] == rec.schema_names[topic], topic
        if ch["schemaEncoding"] == "jsonschema":
            assert json.loads(ch["schema"]) == json.loads(rec.schemas[ch["schemaName"]]), topic


def test_live_server_listens_on_loopback_only_by_default(live_session):
    assert live_session["listening"] == {"127.0.0.1"}


def test_live_run_has_the_plain_runs_kpis(live_session, tmp_path):
    import testbed

    res = testbed.run("S1", overrides=["timing.duration=20", "outputs.plots=false"], out=tmp_path / "plain")
    assert res.status == "ok"
    live = json.loads((live_session["out"] / "run" / "kpis.json").read_text())
    plain = json.loads((tmp_path / "plain" / "kpis.json").read_text())
    assert _without_timing(live) == _without_timing(plain)
    a = read_run(live_session["out"] / "run" / "run.mcap")
    b = read_run(tmp_path / "plain" / "run.mcap")
    assert a.message_counts == b.message_counts
    for v in a.states:
        for k in ("x", "y", "psi", "u", "v", "r"):
            np.testing.assert_array_equal(a.states[v][k], b.states[v][k])


def test_a_late_subscriber_gets_the_static_scene(tmp_path):
    """The map is logged once at t = 0; a client subscribing later gets it from the live
    view, and the MCAP still holds it once."""
    from testbed.logs.live import LiveServer
    from testbed.logs.run_log import RunLog

    with LiveServer(port=0) as server:
        log = RunLog(tmp_path / "run.mcap", metadata={"seed": "0"})
        log.static_scene([np.array([[0.0, 0.0], [10.0, 0.0]])], [], {"rb": (1.0, 0.5, 0.3)})
        log.attach_live(server)
        with connect(server.url, subprotocols=SUBPROTOCOLS, open_timeout=30) as ws:
            chans = {}
            while "/scene/map" not in chans:
                msg = json.loads(ws.recv(timeout=30))
                if msg["op"] == "advertise":
                    chans.update({c["topic"]: c for c in msg["channels"]})
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": chans["/scene/map"]["id"]}]}))
            deadline = time.monotonic() + 30
            while not server.take_resend_static():       # what LiveObserver.on_record checks
                assert time.monotonic() < deadline
                time.sleep(0.01)
            log.resend_static(5.0)
            frame = ws.recv(timeout=30)
            while isinstance(frame, str):
                frame = ws.recv(timeout=30)
            assert frame[0] == 0x01 and struct.unpack_from("<I", frame, 1)[0] == 1 and len(frame) > 13
        log.close()
    assert read_run(tmp_path / "run.mcap").message_counts["/scene/map"] == 1


def test_live_options_need_live(tmp_path):
    from typer.testing import CliRunner

    from testbed.cli import app

    for extra in (["--pace", "2"], ["--port", "9999"], ["--host", "0.0.0.0"]):
        res = CliRunner().invoke(app, ["run", "S1", *extra, "--out", str(tmp_path / "x")])
        assert res.exit_code == 2, (extra, res.output)
        assert "only with --live" in res.stderr
    assert not (tmp_path / "x").exists()


def test_the_live_benchmark_runs_both_modes():
    """`testbed bench live` (the no-client cost of --live --pace 0 is measured there, never
    asserted): a tiny round, both modes, identical KPIs."""
    from testbed.bench import live as bl

    res = bl.run("S1", duration=2.0, rounds=1)
    assert res["kpis_identical"]
    assert len(res["real_time_factor"]["plain"]) == len(res["real_time_factor"]["live"]) == 1
    assert res["cpu_median"]["live"] > 0 and res["live_over_plain"] > 0


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_an_interrupted_live_run_shuts_the_server_down(sig, tmp_path):
    import signal
    import socket

    proc = subprocess.Popen(_testbed("run", "S1", "--live", "--port", "0", "--pace", "1", "--out", str(tmp_path / "r")),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        m = re.search(r"ws://([0-9.]+):(\d+)", proc.stdout.readline())
        assert m
        port = int(m.group(2))
        with connect(m.group(0), subprotocols=SUBPROTOCOLS, open_timeout=30):
            pass
        time.sleep(2.0)                       # paced at real time: the run is in its loop
        proc.send_signal(getattr(signal, sig))
        proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130
    with pytest.raises(OSError, match=r"(?i)refused|errno"):     # the server is gone: nothing listens
        socket.create_connection(("127.0.0.1", port), timeout=2).close()
    rec = read_run(tmp_path / "r" / "run.mcap")
    assert rec.complete and any(e.name == "interrupted" for e in rec.events)
