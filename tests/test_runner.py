"""Closed-loop runs: determinism, outputs, MCAP contents, and a run killed with SIGKILL."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ROOT, run_cli
from testbed.logs.log_reader import read_run
from testbed.sim.runner import run_scenario
from testbed.scenario.schema import load

SHORT = ["timing.duration=12", "timing.kpi_warmup=2"]


def _strip(k):
    k = dict(k)
    for f in ("wall_time_s", "real_time_factor", "solver"):
        k.pop(f)
    return k


@pytest.mark.parametrize("name", ["S3", "S2", "E4"])
def test_same_seed_same_results(tmp_path, name):
    sc, text = load(name, SHORT)
    a = run_scenario(sc, text, tmp_path / "a")
    b = run_scenario(sc, text, tmp_path / "b")
    assert a.status == b.status == "ok"
    assert _strip(json.loads((tmp_path / "a/kpis.json").read_text())) == \
        _strip(json.loads((tmp_path / "b/kpis.json").read_text()))
    ra, rb = read_run(tmp_path / "a/run.mcap"), read_run(tmp_path / "b/run.mcap")
    for v in ra.states:
        for f in ("t", "x", "y", "psi", "u", "v", "r"):
            np.testing.assert_array_equal(ra.states[v][f], rb.states[v][f])
    for v, vals in a.kpis["vessels"].items():
        assert all(np.isfinite(x) for x in vals.values()), (v, vals)


def test_run_outputs_and_mcap_channels(tmp_path):
    out = tmp_path / "run"
    res = run_cli("run", "S1", "--out", out, "--set", "timing.duration=6", "--set", "timing.kpi_warmup=1")
    assert res.returncode == 0, res.stderr
    for f in ("run.mcap", "kpis.json", "tracks.png", "states.png", "distances.png"):
        assert (out / f).is_file(), f
    k = json.loads((out / "kpis.json").read_text())
    for key in ("scenario", "seed", "sim_time_s", "wall_time_s", "real_time_factor", "d_safe",
                "min_separation", "vessel_contacts", "wall_contacts", "obstacle_contacts", "vessels", "solver"):
        assert key in k, key
    for v in ("leader", "follower1", "follower2"):
        assert set(k["vessels"][v]) >= {"guidance_rmse", "control_rmse", "heading_rmse",
                                        "thrust_effort", "thrust_change"}
    for c in ("milp", "pi"):
        assert set(k["solver"][c]) >= {"median_ms", "p99_ms", "failures", "fallbacks"}
    rec = read_run(out / "run.mcap")
    schemas = rec.schema_names
    assert schemas["/tf"] == "foxglove.FrameTransform"
    assert schemas["/scene/map"] == "foxglove.SceneUpdate"
    assert schemas["/leader/plan"] == "foxglove.SceneUpdate"
    for v in ("leader", "follower1", "follower2"):
        assert f"/{v}/state" in schemas and f"/{v}/thrust" in schemas
        assert f"/{v}/solver/milp" in schemas
    assert "/kpis" in schemas
    assert rec.metadata["seed"] == "0" and "scenario_yaml" in rec.metadata and "git_commit" in rec.metadata
    assert rec.metadata["version.mujoco"] == "4.0.0"
    assert b"<mujoco" in rec.attachments["model.xml"]
    # logged states at 10 Hz from t = 0
    np.testing.assert_allclose(rec.states["leader"]["t"][:3], [0.0, 0.1, 0.2], atol=1e-9)


def test_rerun_reproduces(tmp_path):
    out = tmp_path / "run"
    assert run_cli("run", "S3", "--out", out, "--set", "timing.duration=5").returncode == 0
    res = run_cli("rerun", out / "run.mcap", "--out", tmp_path / "again")
    assert res.returncode == 0, res.stderr
    a, b = read_run(out / "run.mcap"), read_run(tmp_path / "again/run.mcap")
    assert a.complete and b.complete
    assert set(a.states) == set(b.states) == {"leader", "follower1", "follower2"}
    for v in a.states:                     # every vessel, every state field, thrust: bit for bit
        for k in ("t", "x", "y", "psi", "u", "v", "r"):
            np.testing.assert_array_equal(a.states[v][k], b.states[v][k], err_msg=f"{v}.{k}")
        np.testing.assert_array_equal(a.thrust[v]["u"], b.thrust[v]["u"], err_msg=f"{v} thrust")
        assert len(a.states[v]["t"]) == 51
    assert [(e.t, e.name, e.message) for e in a.events] == [(e.t, e.name, e.message) for e in b.events]
    assert a.metadata["scenario_yaml"] == b.metadata["scenario_yaml"] and a.metadata["seed"] == b.metadata["seed"]
    ka = json.loads((out / "kpis.json").read_text())
    kb = json.loads((tmp_path / "again" / "kpis.json").read_text())
    assert _strip(ka) == _strip(kb)


_KILL_AT = """
import os, signal, sys
import testbed
from testbed.sim.observers import Observer

T = float(sys.argv[2])

class KillAt(Observer):
    # after the MCAP observer has logged the state at T: the process dies as by the OOM killer
    def on_record(self, sim, t):
        if t >= T - 1e-9:
            os.kill(os.getpid(), signal.SIGKILL)

testbed.run("S1", overrides=["timing.duration=600", "outputs.plots=false"], out=sys.argv[1],
            observers=[KillAt()])
"""


@pytest.mark.parametrize("t_kill", [5.9])
def test_sigkill_keeps_all_but_the_last_second(tmp_path, t_kill):
    """A run killed with SIGKILL at a known simulated time keeps every state up to at most
    1 s of simulated time before it (the log is flushed every simulated second), without
    gaps, and is marked incomplete."""
    out = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, "-c", _KILL_AT, str(out), str(t_kill)], env=env, cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == -signal.SIGKILL, p.stderr[-2000:]
    rec = read_run(out / "run.mcap")
    assert not rec.complete
    for v in ("leader", "follower1", "follower2"):
        t_states = rec.states[v]["t"]
        np.testing.assert_allclose(t_states, np.arange(len(t_states)) * 0.1, atol=1e-6)   # from 0, no gaps
        lost = t_kill - t_states[-1]
        assert 0.0 <= lost <= 1.0 + 1e-6, f"{v}: lost {lost:.2f} s of simulated time"
    # the thrust and solver topics reach as far as the states
    assert rec.thrust["leader"]["t"][-1] >= t_kill - 1.0 - 1e-6


def test_sigterm_closes_the_log(tmp_path):
    out = tmp_path / "term"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "testbed", "run", "S1", "--out", str(out),
                             "--set", "timing.duration=600"], env=env, cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        time.sleep(0.5)
        p = out / "run.mcap"
        if p.exists() and p.stat().st_size > 100_000:
            break
    proc.send_signal(signal.SIGTERM)
    rc = proc.wait(timeout=60)
    assert rc == 130
    rec = read_run(out / "run.mcap")
    assert rec.complete
    assert any(e.name == "interrupted" for e in rec.events)
    assert (out / "kpis.json").is_file()
