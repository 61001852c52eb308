"""Sensitivity sweeps: a tiny study end to end on the process pool, resume after an
interruption, the same records on Dask, bad study files refused before any run, the report."""

import logging
import re
import sqlite3
import textwrap

import pytest

from conftest import ROOT
from testbed.studies.study import StudyError, plan
from testbed.studies.sweep import read_records, sweep

TINY = ROOT / "scenarios" / "studies" / "tiny.yaml"


def _kpis(records):
    out = {}
    for r in records:
        k = dict(r["kpis"])
        for f in ("wall_time_s", "real_time_factor", "solver"):
            k.pop(f, None)
        out[r["label"]] = (r["status"], r["passed"], k, r["metrics"])
    return out


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("pool")
    return out, sweep(TINY, out, workers=2, progress=False)


def test_pool_end_to_end(pool_run):
    out, res = pool_run
    assert res.planned == 3 and res.ran == 3 and res.skipped == 0 and res.complete
    assert {r["label"] for r in res.records} == {"S4/pi/nominal/s0", "S4/pi/m11=0.8/s0", "S4/pi/m11=1.2/s0"}
    for r in res.records:
        assert r["status"] == "ok" and r["passed"], r
        assert r["metrics"]["control_rmse"] > 0
        assert r["mcap"] is None                      # passing runs keep no MCAP
    assert not (out / "mcap").exists()
    import pyarrow.parquet as pq

    t = pq.read_table(out / "records.parquet")
    assert t.num_rows == 3
    assert {"run_id", "label", "p.m11", "m.control_rmse", "t.0", "passed", "k.min_separation"} <= set(t.column_names)
    assert sorted(t.column("p.m11").to_pylist()) == [0.8, 1.0, 1.2]
    con = sqlite3.connect(out / "records.sqlite")
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    con.close()


def test_resume_recomputes_nothing(tmp_path, pool_run, caplog):
    caplog.set_level(logging.INFO, logger="testbed.studies.sweep")
    first = sweep(TINY, tmp_path, workers=1, progress=False, max_runs=1)     # "interrupted" after 1 run
    assert first.ran == 1 and first.remaining == 2 and not first.complete
    caplog.clear()
    second = sweep(TINY, tmp_path, workers=2, progress=False)
    assert "skipping 1 finished runs" in caplog.text
    assert second.skipped == 1 and second.ran == 2 and second.complete
    recs = read_records(tmp_path / "records.sqlite")
    assert len(recs) == 3 and {r.run_id for r in plan(TINY).runs} == set(recs)
    done_first = first.records[0]["run_id"]
    assert recs[done_first]["finished_at"] == pytest.approx(
        next(r for r in first.records if r["run_id"] == done_first)["finished_at"])   # not rerun
    caplog.clear()
    third = sweep(TINY, tmp_path, workers=2, progress=False)
    assert "skipping 3 finished runs" in caplog.text and third.ran == 0
    assert "skipping 3 finished runs" in (tmp_path / "sweep.log").read_text()
    # deterministic: the resumed records equal the uninterrupted ones
    assert _kpis(third.records) == _kpis(pool_run[1].records)


def test_dask_same_records(tmp_path, pool_run):
    import dask.distributed as distributed     # in the test environment (requirements.lock: the dask extra)
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        res = sweep(TINY, tmp_path, scheduler=client, progress=False)
    finally:
        client.close()
        cluster.close()
    assert res.ran == 3
    assert _kpis(res.records) == _kpis(pool_run[1].records)


def _study(tmp_path, body):
    p = tmp_path / "bad.yaml"
    base = textwrap.dedent("""\
        name: bad
        scenarios: [S4]
        overrides: [timing.duration=8]
        parameters:
          - {name: m11, target: vessels.all.plant_params.m11, scale: [0.9, 1.1]}
        design: {kind: oat}
        """)
    p.write_text(body if body.startswith("name:") else base + body)
    return p


@pytest.mark.parametrize("body, field", [
    ("colour: red\n", "colour: unknown field"),
    (textwrap.dedent("""\
        name: bad
        scenarios: [S4]
        parameters:
          - {name: foo, target: vessels.all.plant_params.foo, scale: [0.9, 1.1]}
        design: {kind: oat}
        """), "parameters.0"),
    (textwrap.dedent("""\
        name: bad
        scenarios: [S4]
        parameters:
          - {name: m11, target: vessels.all.plant_params.m11, range: [2.0, 2.0]}
        design: {kind: mc, samples: 4}
        """), "parameters.0"),
    (textwrap.dedent("""\
        name: bad
        scenarios: [S4]
        parameters:
          - {name: m11, target: vessels.all.plant_params.m11, scale: []}
        design: {kind: oat}
        """), "parameters.0"),
    (textwrap.dedent("""\
        name: bad
        scenarios: [S4]
        parameters:
          - {name: m11, target: vessels.all.plant_params.m11, scale: [0.9, 1.1]}
        design: {kind: mc, samples: 0}
        """), "design.samples"),
    ("metrics:\n  - {name: x, path: vessels.*.nonsense}\n", "metrics.0.path"),
    ('thresholds: ["nonsense >= 1"]\n', "thresholds.0"),
    ("controllers: [warp_drive]\n", "controllers.0"),
    (textwrap.dedent("""\
        name: bad
        scenarios: [S4]
        parameters:
          - {name: lag, target: plant.thrusters.spin, range: [0.1, 0.2], points: 2}
        design: {kind: grid}
        """), "parameters.0"),
    (textwrap.dedent("""\
        name: bad
        scenarios: [S4]
        parameters:
          - {name: d, target: plant.comm.delay, scale: [0.5, 2.0]}
        design: {kind: oat}
        """), "parameters.0.scale"),
])
def test_bad_study_refused_before_any_run(tmp_path, body, field):
    p = _study(tmp_path, body)
    out = tmp_path / "out"
    with pytest.raises(StudyError, match=re.escape(field)) as exc:
        sweep(p, out, workers=1, progress=False)
    msg = str(exc.value)
    assert str(p) in msg and field in msg, msg
    assert not (out / "records.sqlite").exists()


def test_report_tornado(tmp_path, pool_run):
    from testbed.studies.report import report, wilson

    out, _ = pool_run
    path = report(out)
    text = path.read_text()
    assert "![tornado S4 / pi](tornado_S4_pi.png)" in text
    assert (out / "tornado_S4_pi.png").stat().st_size > 1000
    assert "P(fail)" in text
    lo, hi = wilson(0, 3)
    assert lo == 0.0 and 0.4 < hi < 0.6


def test_shipped_studies_plan():
    for name, n in (("oat_table1", 50), ("mc_s6", 200), ("tiny", 3)):
        pl = plan(ROOT / "scenarios" / "studies" / f"{name}.yaml")
        assert len(pl.runs) == n and len({r.run_id for r in pl.runs}) == n
