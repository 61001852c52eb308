"""`reproduce` and `regress` run their scenarios one after another (no worker processes); a
Ctrl-C stops them at the interrupted run: no report, no baseline or verdict from a partial
run, and the next scenario never starts."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import ROOT


def _wait_for(path: Path, proc, timeout: float = 240) -> None:
    t0 = time.monotonic()
    while not (path.is_file() and path.stat().st_size > 20_000):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, f"{path} never appeared"
        time.sleep(0.2)


def test_ctrl_c_stops_reproduce_without_a_report(tmp_path):
    """Ctrl-C while the matrix's runs are on the sweep engine: exit 130, no report and no
    results from a partial matrix, and no run recorded as finished (a rerun resumes)."""
    import sqlite3
    import time

    out = tmp_path / "rep"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "testbed", "reproduce", "--only", "S1,S2", "--duration", "600",
                             "--seeds", "1", "--workers", "1", "--out", str(out)], env=env, cwd=tmp_path,
                            start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log, t0 = out / "sweep" / "sweep.log", time.monotonic()
    while not (log.is_file() and "running" in log.read_text()):      # the runs are handed out
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < 240, f"{log}: the sweep never started"
        time.sleep(0.2)
    time.sleep(2.0)                                   # a 600 s run is in flight now
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)     # the old code went on to run S2 (600 s)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr, stderr
    assert not (out / "report.md").exists() and not (out / "results.json").exists()
    con = sqlite3.connect(out / "sweep" / "records.sqlite")
    try:
        done = con.execute("select count(*) from records where status = 'ok'").fetchone()[0]
    finally:
        con.close()
    assert done == 0


_REGRESS = """
import sys
from pathlib import Path
from testbed.regression.regress import regress

d = Path(sys.argv[1])
try:
    regress(update=True, out_dir=d / "out", set_file=d / "set.yaml", baseline_dir=d / "baselines", render=False)
except KeyboardInterrupt:
    sys.exit(130)
"""


def test_ctrl_c_during_regress_update_writes_no_baseline(tmp_path):
    (tmp_path / "set.yaml").write_text("entries:\n  - {name: long, scenario: S1, overrides: [timing.duration=600]}\n"
                                       "  - {name: next, scenario: S4, overrides: [timing.duration=5]}\n")
    (tmp_path / "baselines").mkdir()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", _REGRESS, str(tmp_path)], env=env, cwd=tmp_path,
                            start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(tmp_path / "out" / "long" / "run.mcap", proc)
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "long: interrupted; stopping" in stdout
    assert list((tmp_path / "baselines").iterdir()) == []          # the old code wrote long.json from it
    assert not (tmp_path / "out" / "next").exists() and not (tmp_path / "out" / "summary.md").exists()
