"""Run a study (testbed/studies/study.py): plan, execute in parallel, store records, resume, export.

``sweep(study_path, out_dir)`` plans the runs (every run's overrides validated before any run
starts), skips those whose record is already in ``out_dir/records.sqlite`` (log line
"skipping N finished runs"), and runs the rest on

* a local pool (default): ``testbed.workers.run_tasks``, ``workers`` long-lived processes
  (default ``os.cpu_count()``; ``forkserver`` context), one run per task, one BLAS/OpenMP
  thread per worker; or
* Dask: ``scheduler="local"`` starts a ``dask.distributed.LocalCluster`` (``workers``
  single-threaded worker processes), ``scheduler="tcp://host:8786"`` connects to a running
  scheduler; tasks go through ``Client.submit`` / ``as_completed`` (needs the ``[dask]`` extra).
  Remote workers need the same checkout/package; they send back the MCAP bytes when kept.

A record is keyed by the run id: a hash of (scenario YAML after overrides, seed, code version
= git commit + hash of the run-relevant source). Each record is written as soon as its run
finishes (SQLite, WAL mode, one writer: this process), so a sweep interrupted in any way and
restarted with the same command recomputes nothing that finished. Runs that raise are recorded
with status "error" and the traceback (rerun with ``retry_errors=True``).

Interruption and faults (local pool; ``testbed/workers.py``):

* Ctrl-C (SIGINT) or SIGTERM to the main process stops at once: no new run starts, the runs in
  flight are abandoned (not recorded: a resume reruns them), every worker gets SIGTERM and,
  after ``GRACE_S`` s, SIGKILL; a second Ctrl-C kills them at once. What finished is exported,
  and :class:`SweepResult` says ``interrupted`` (the CLI exits 130).
* A worker that dies during a run (a segfault in a native library, the OOM killer) records that
  run with status "crashed": the signal or exit code, and the ``testbed run`` command with the
  scenario and overrides that reproduce it (also written to ``crashed/<run_id>.yaml``). The
  sweep goes on with a fresh worker. A resume does not retry a recorded crash unless
  ``retry_crashed=True`` (``--retry-crashed``). ``abort_worker`` in a study (for tests only)
  makes chosen runs kill their own worker.

Workers write into ``out_dir/.tmp/`` (removed at the end, also after an interruption), never
into the system's temporary folder.

Each run writes its outputs (no plots) into a temporary folder; ``run.mcap`` is moved to
``out_dir/mcap/<run_id>.mcap`` only for failing runs (a threshold failed or status != ok),
runs listed in ``keep_mcap``, or every run with ``mcap: all``. At the end
``out_dir/records.parquet`` (pyarrow) holds one row per planned run: labels, parameter levels
(``p.<name>``), metrics (``m.<name>``), thresholds (``t.<i>``), ``passed`` and the flattened KPIs
(``k.<path>``).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import shutil
import sqlite3
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any, Optional

log = logging.getLogger("testbed.studies.sweep")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS records (
    run_id TEXT PRIMARY KEY,
    label TEXT NOT NULL,
    scenario TEXT, case_name TEXT, point INTEGER, point_label TEXT, seed INTEGER,
    levels TEXT, run_values TEXT,
    status TEXT NOT NULL, passed INTEGER NOT NULL,
    metrics TEXT, thresholds TEXT, kpis TEXT,
    error TEXT, mcap TEXT,
    wall_time_s REAL, worker TEXT, finished_at REAL,
    code_version TEXT, scenario_yaml TEXT
);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);
"""
_COLUMNS_ADDED = (("crash", "TEXT"),)      # columns newer than the first schema (added to old files)


@dataclasses.dataclass
class SweepResult:
    out_dir: Path
    planned: int                 # planned runs (labels)
    unique: int                  # distinct run ids among them
    skipped: int                 # already finished before this call
    ran: int                     # finished in this call
    errors: int                  # runs that raised (all records)
    crashed: int                 # runs whose worker died (all records)
    failed: int                  # records that failed a threshold or status != ok
    remaining: int               # planned runs without a record (max_runs or interruption)
    wall_time_s: float
    db_path: Path
    parquet_path: Optional[Path]
    records: list[dict]          # one per planned run that has a record (plan order)
    interrupted: str | None = None   # "SIGINT" / "SIGTERM" if a signal stopped this call
    abandoned: int = 0           # runs in flight when it stopped (not recorded; a resume reruns them)
    skipped_crashed: int = 0     # of ``skipped``: recorded crashes not retried

    @property
    def runs_per_minute(self) -> float:
        return 60.0 * self.ran / self.wall_time_s if self.wall_time_s > 0 else 0.0

    @property
    def complete(self) -> bool:
        return self.remaining == 0 and self.interrupted is None


# ------------------------------------------------------------------------------- worker

WORKER_ENV = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")}
"""One thread per worker process: the pool is the parallelism."""


def _worker_init() -> None:
    for k, v in WORKER_ENV.items():
        os.environ.setdefault(k, v)


def _abort_observer(spec: dict):
    """For tests (``abort_worker`` in a study): an observer that kills this process at
    simulated time ``spec['at']`` as ``spec['how']`` says."""
    from testbed.sim.observers import Observer

    class _AbortWorker(Observer):
        def on_period_end(self, sim, t: float) -> None:
            if t + 1e-9 < spec["at"]:
                return
            import signal

            if spec["how"] == "exit":
                os._exit(70)
            if spec["how"] == "hang":
                signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM, signal.SIGHUP})
                while True:
                    time.sleep(1.0)
            if spec["how"] == "segv":
                try:
                    import resource

                    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))     # no core file
                except (ImportError, ValueError, OSError):
                    pass
                os.kill(os.getpid(), signal.SIGSEGV)
            os.kill(os.getpid(), signal.SIGKILL)

    return _AbortWorker()


def run_task(task: dict) -> dict:
    """Run one planned run (plain-data task, so it pickles to any worker). Returns the record."""
    import socket

    t0 = time.perf_counter()
    rec: dict[str, Any] = {"run_id": task["run_id"], "worker": f"{socket.gethostname()}:{os.getpid()}"}
    tmp_root = task.get("tmp_dir")
    if tmp_root:
        Path(tmp_root).mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f"sweep-{task['run_id']}-", dir=tmp_root or None))
    try:
        import yaml

        from testbed.sim.runner import _jsonable, run_scenario
        from testbed.scenario.schema import Scenario, check_semantics
        from testbed.studies.study import evaluate

        raw = yaml.safe_load(task["yaml_text"])
        write_mcap = task["mcap_mode"] != "none" or task["keep"]
        raw.setdefault("outputs", {})
        raw["outputs"] = {**raw["outputs"], "plots": False, "video": False, "mcap": write_mcap}
        sc = Scenario.model_validate(raw)
        check_semantics(sc, task["label"])
        obs = [_abort_observer(task["abort"])] if task.get("abort") else []
        res = run_scenario(sc, task["yaml_text"], tmp, progress=False, write_outputs=write_mcap, observers=obs)
        kpis = _jsonable(res.kpis)
        kpis.pop("contacts", None)
        metrics, thr, passed = evaluate(task["study"], kpis, res.status)
        rec.update(status=res.status, passed=passed, metrics=metrics, thresholds=thr, kpis=kpis, error=None)
        keep = write_mcap and (task["keep"] or task["mcap_mode"] == "all" or not passed)
        mc = tmp / "run.mcap"
        rec["mcap_bytes"] = mc.read_bytes() if keep and mc.is_file() else None
    except Exception:
        rec.update(status="error", passed=False, metrics={}, thresholds=[], kpis={}, error=traceback.format_exc(),
                   mcap_bytes=None)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rec["wall_time_s"] = time.perf_counter() - t0
    return rec


# ------------------------------------------------------------------------------- storage

def _connect(path: Path) -> sqlite3.Connection:
    con = sqlite3.connect(path, timeout=30)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA synchronous=NORMAL")
    con.executescript(_SCHEMA)
    have = {r[1] for r in con.execute("PRAGMA table_info(records)")}
    for name, kind in _COLUMNS_ADDED:
        if name not in have:
            con.execute(f"ALTER TABLE records ADD COLUMN {name} {kind}")
    con.commit()
    return con


_STORE_COLUMNS = ("run_id", "label", "scenario", "case_name", "point", "point_label", "seed", "levels",
                  "run_values", "status", "passed", "metrics", "thresholds", "kpis", "error", "mcap",
                  "wall_time_s", "worker", "finished_at", "code_version", "scenario_yaml", "crash")


def _store(con: sqlite3.Connection, run, rec: dict, mcap_rel: str | None, code_version: str) -> None:
    con.execute(
        f"INSERT OR REPLACE INTO records ({', '.join(_STORE_COLUMNS)}) VALUES ({','.join('?' * len(_STORE_COLUMNS))})",
        (run.run_id, run.label, run.scenario, run.case, run.point, run.point_label, run.seed,
         json.dumps(run.levels), json.dumps(run.values), rec["status"], int(bool(rec["passed"])),
         json.dumps(rec["metrics"], allow_nan=True), json.dumps(rec["thresholds"], allow_nan=True),
         json.dumps(rec["kpis"], allow_nan=True), rec.get("error"), mcap_rel, rec["wall_time_s"], rec.get("worker"),
         time.time(), code_version, run.yaml_text,
         json.dumps(rec["crash"]) if rec.get("crash") else None))
    con.commit()


def read_records(db_path: Path) -> dict[str, dict]:
    """run_id -> record (JSON columns decoded)."""
    con = sqlite3.connect(db_path, timeout=30)
    con.row_factory = sqlite3.Row
    try:
        rows = con.execute("SELECT * FROM records").fetchall()
    finally:
        con.close()
    out = {}
    for r in rows:
        d = dict(r)
        for k in ("levels", "run_values", "metrics", "thresholds", "kpis"):
            d[k] = json.loads(d[k]) if d[k] else ({} if k != "thresholds" else [])
        d["crash"] = json.loads(d["crash"]) if d.get("crash") else None
        d["passed"] = bool(d["passed"])
        out[d["run_id"]] = d
    return out


def _flatten(d: dict, prefix: str) -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        elif isinstance(v, (int, float, str, bool)) or v is None:
            out[key] = v
    return out


def plan_rows(pl, records: dict[str, dict]) -> list[dict]:
    """One flat row per planned run that has a record, in plan order (labels from the plan)."""
    rows = []
    for i, r in enumerate(pl.runs):
        rec = records.get(r.run_id)
        if rec is None:
            continue
        row = {"run_id": r.run_id, "label": r.label, "scenario": r.scenario, "case": r.case, "point": r.point,
               "point_label": r.point_label, "seed": r.seed, "status": rec["status"], "passed": rec["passed"],
               "wall_time_s": rec["wall_time_s"], "mcap": rec["mcap"], "error": rec["error"],
               "crash": _crash_text(rec.get("crash"))}
        for p in pl.study.parameters:
            lv = r.levels.get(p.name)
            row[f"p.{p.name}"] = (1.0 if p.relative else math.nan) if lv is None else float(lv)
        for m in pl.study.metrics:
            v = rec["metrics"].get(m.name)
            row[f"m.{m.name}"] = math.nan if v is None else float(v)
        for ti, t in enumerate(pl.study.thresholds):
            res = rec["thresholds"][ti] if ti < len(rec["thresholds"]) else None
            row[f"t.{ti}"] = bool(res["passed"]) if res else False
        for k, v in _flatten(rec["kpis"], "k.").items():
            if k not in ("k.scenario", "k.status"):
                row[k] = v
        rows.append(row)
    return rows


def _crash_text(crash: dict | None) -> str | None:
    if not crash:
        return None
    if crash.get("signal") is not None:
        return f"signal {crash['signal']} ({crash.get('signal_name')})"
    if crash.get("exit_code") is not None:
        return f"exit code {crash['exit_code']}"
    return crash.get("note") or "died"


def export_parquet(rows: list[dict], path: Path) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols: dict[str, list] = {}
    keys: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols[k] = []
                keys.append(k)
    for k in keys:
        vals = [r.get(k) for r in rows]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) or v is None for v in vals) and \
                any(isinstance(v, float) for v in vals):
            vals = [math.nan if v is None else float(v) for v in vals]
        cols[k] = vals
    table = pa.table({k: pa.array(v) for k, v in cols.items()})
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return path


# --------------------------------------------------------------------------------- sweep

def _progress_bar(total: int, enabled: bool):
    if enabled and sys.stderr.isatty() and total:
        from tqdm import tqdm

        return tqdm(total=total, desc="sweep", unit="run")
    return None


def sweep(study_path: str | Path, out_dir: str | Path, workers: int | None = None, scheduler: Any = None,
          progress: bool = True, max_runs: int | None = None, retry_errors: bool = False,
          export: bool = True, retry_crashed: bool = False) -> SweepResult:
    """Run a study into ``out_dir``; see the module docstring. ``max_runs`` caps the runs started
    in this call (the rest stay for the next call). ``scheduler`` may also be a
    ``dask.distributed.Client`` (left open). Raises StudyError (nothing run, nothing written)
    for a bad study, TestbedError for a bad ``workers`` or ``scheduler``."""
    from testbed.errors import TestbedError
    from testbed.studies.study import plan as make_plan

    t_start = time.perf_counter()
    if isinstance(scheduler, str) and not scheduler.strip():
        scheduler = None
    if workers is not None and workers < 1:
        raise TestbedError(f"--workers {workers}: must be >= 1")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise TestbedError(f"--out {out_dir}: exists and is not a folder")
    pl = make_plan(study_path)          # validates every run before anything starts
    if isinstance(scheduler, str):
        _check_dask(scheduler)
    out_dir.mkdir(parents=True, exist_ok=True)
    fh = logging.FileHandler(out_dir / "sweep.log")
    fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(fh)
    if log.level == logging.NOTSET:
        log.setLevel(logging.INFO)
    try:
        return _sweep(pl, out_dir, workers, scheduler, progress, max_runs, retry_errors, retry_crashed, export,
                      t_start)
    finally:
        log.removeHandler(fh)
        fh.close()


def _check_dask(scheduler: str) -> None:
    from testbed.errors import TestbedError

    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        raise TestbedError(f"--scheduler {scheduler}: dask.distributed is not installed: "
                           "pip install 'roboat-testbed[dask]'") from None
    if scheduler != "local" and "://" not in scheduler:
        raise TestbedError(f"--scheduler {scheduler!r}: expected 'local' or a scheduler address tcp://host:port")


def _crash_record(run, crash: dict, wall: float) -> dict:
    """The record of a run whose worker died: status 'crashed', the signal or exit code,
    and the command that reproduces it."""
    crash = {**crash, "reproduce": run.command(), "scenario": run.source or run.scenario,
             "overrides": list(run.overrides)}
    what = _crash_text(crash)
    return {"run_id": run.run_id, "status": "crashed", "passed": False, "metrics": {}, "thresholds": [], "kpis": {},
            "error": f"worker crashed ({what}) during the run; reproduce: {crash['reproduce']}",
            "mcap_bytes": None, "wall_time_s": wall, "worker": f"pid {crash.get('pid')}", "crash": crash}


def _sweep(pl, out_dir, workers, scheduler, progress, max_runs, retry_errors, retry_crashed, export,
           t_start) -> SweepResult:
    db_path = out_dir / "records.sqlite"
    con = _connect(db_path)
    st = pl.study
    con.execute("INSERT OR REPLACE INTO meta VALUES ('study_yaml', ?)", (pl.study_text,))
    con.execute("INSERT OR REPLACE INTO meta VALUES ('study_path', ?)", (str(Path(pl.study_path).resolve()),))
    con.execute("INSERT OR REPLACE INTO meta VALUES ('code_version', ?)", (pl.code_version,))
    con.commit()
    done = {r[0]: r[1] for r in con.execute("SELECT run_id, status FROM records")}
    unique: dict[str, Any] = {}
    for r in pl.runs:
        unique.setdefault(r.run_id, r)

    def kept(status: str) -> bool:
        return not ((status == "error" and retry_errors) or (status == "crashed" and retry_crashed))

    finished = {rid for rid, status in done.items() if rid in unique and kept(status)}
    crashed_kept = sum(1 for rid in finished if done[rid] == "crashed")
    todo = [r for rid, r in unique.items() if rid not in finished]
    stale = len(set(done) - set(unique))
    log.info("study %s: %d planned runs (%d distinct), code version %s", st.name, len(pl.runs), len(unique),
             pl.code_version)
    log.info("skipping %d finished runs%s", len(finished),
             f" ({crashed_kept} of them crashed; --retry-crashed reruns those)" if crashed_kept else "")
    if stale:
        log.info("%d records in %s belong to no run of this plan (other code version or study); ignored",
                 stale, db_path)
    if max_runs is not None:
        todo = todo[:max(0, max_runs)]
    keep = set()
    for k in st.keep_mcap:
        keep |= {r.run_id for r in pl.runs if r.label == k or r.run_id.startswith(k)}
    aborts = {}
    for a in st.abort_worker:
        for r in pl.runs:
            if r.label == a.run or r.run_id.startswith(a.run):
                aborts[r.run_id] = {"how": a.how, "at": a.at}
    study_data = st.model_dump(mode="json")
    tmp_dir = out_dir / ".tmp"
    tasks = [{"run_id": r.run_id, "label": r.label, "yaml_text": r.yaml_text, "study": study_data,
              "mcap_mode": st.mcap, "keep": r.run_id in keep, "abort": aborts.get(r.run_id),
              "tmp_dir": None if scheduler is not None else str(tmp_dir)} for r in todo]
    by_id = {r.run_id: r for r in todo}
    n_workers = max(1, workers or os.cpu_count() or 1)
    ran = 0
    bar = _progress_bar(len(tasks), progress)
    mcap_dir = out_dir / "mcap"
    started: dict[str, float] = {}

    def handle(rec: dict) -> None:
        nonlocal ran
        run = by_id[rec["run_id"]]
        if rec["status"] == "interrupted":
            log.warning("run %s interrupted; not recorded", run.label)
            return
        mcap_rel = None
        if rec.get("mcap_bytes"):
            mcap_dir.mkdir(exist_ok=True)
            dst = mcap_dir / f"{run.run_id}.mcap"
            tmp = dst.with_name(f".{dst.name}.tmp")
            tmp.write_bytes(rec["mcap_bytes"])
            os.replace(tmp, dst)
            mcap_rel = str(dst.relative_to(out_dir))
        if rec["status"] == "crashed":
            cdir = out_dir / "crashed"
            cdir.mkdir(exist_ok=True)
            (cdir / f"{run.run_id}.yaml").write_text(run.yaml_text)
        _store(con, run, rec, mcap_rel, pl.code_version)
        ran += 1
        msg = {"error": "error", "crashed": "CRASHED"}.get(rec["status"], "pass" if rec["passed"] else "FAIL")
        log.info("finished %s (%s) %s in %.1f s [%d/%d]", run.label, run.run_id, msg, rec["wall_time_s"], ran,
                 len(tasks))
        if rec["status"] == "error":
            log.error("run %s raised:\n%s", run.label, rec["error"])
        if rec["status"] == "crashed":
            log.error("run %s: %s (scenario as run: %s)", run.label, rec["error"],
                      out_dir / "crashed" / f"{run.run_id}.yaml")
        if bar is not None:
            bar.update(1)

    def crashed(task: dict, crash: dict) -> None:
        wall = time.perf_counter() - started.get(task["run_id"], time.perf_counter())
        handle(_crash_record(by_id[task["run_id"]], crash, wall))

    if tasks:
        log.info("running %d runs on %s", len(tasks),
                 f"dask {scheduler if isinstance(scheduler, str) else 'client'}" if scheduler is not None else f"a process pool of {n_workers} workers")
    interrupted, abandoned = None, 0
    try:
        if not tasks:
            pass
        elif scheduler is not None:
            interrupted, abandoned = _run_dask(tasks, scheduler, n_workers, handle, crashed)
        else:
            interrupted, abandoned = _run_pool(tasks, n_workers, handle, crashed, started)
    finally:
        if bar is not None:
            bar.close()
        shutil.rmtree(tmp_dir, ignore_errors=True)
        records = read_records(db_path)
        con.close()
    rows = plan_rows(pl, records)
    parquet = export_parquet(rows, out_dir / "records.parquet") if export and rows else None
    recs = [records[r.run_id] | {"label": r.label} for r in pl.runs if r.run_id in records]
    remaining = sum(1 for rid in unique if rid not in records)
    wall = time.perf_counter() - t_start
    res = SweepResult(out_dir, len(pl.runs), len(unique), len(finished), ran,
                      sum(1 for r in recs if r["status"] == "error"), sum(1 for r in recs if r["status"] == "crashed"),
                      sum(1 for r in recs if not r["passed"]), remaining, wall, db_path, parquet, recs,
                      interrupted, abandoned, crashed_kept)
    if interrupted:
        log.warning("sweep %s interrupted by %s: %d run(s) in flight abandoned (a resume reruns them)", st.name,
                    interrupted, abandoned)
    log.info("sweep %s: %d ran, %d skipped, %d remaining, %d failing, %d crashed; %.1f s (%.1f runs/min)", st.name,
             ran, len(finished), remaining, res.failed, res.crashed, wall, res.runs_per_minute)
    return res


def _run_pool(tasks: list[dict], n_workers: int, handle, crashed, started: dict) -> tuple[str | None, int]:
    from testbed.workers import run_tasks

    def on_start(task):
        started[task["run_id"]] = time.perf_counter()

    def on_crash(task, crash):
        crashed(task, crash.as_dict())

    def on_raise(task, tb):                 # run_task records exceptions itself; this is BaseException
        handle({"run_id": task["run_id"], "status": "error", "passed": False, "metrics": {}, "thresholds": [],
                "kpis": {}, "error": tb, "mcap_bytes": None,
                "wall_time_s": time.perf_counter() - started.get(task["run_id"], time.perf_counter())})

    out = run_tasks(tasks, run_task, n_workers, lambda task, rec: handle(rec), on_crash, on_raise,
                    env=WORKER_ENV, on_start=on_start, log=lambda m: log.warning("%s", m))
    return out.interrupted, out.abandoned


def _run_dask(tasks: list[dict], scheduler, n_workers: int, handle, crashed) -> tuple[str | None, int]:
    from dask.distributed import Client, LocalCluster, as_completed

    from testbed.workers import _Signals

    try:
        from distributed import KilledWorker
    except ImportError:                     # pragma: no cover
        KilledWorker = RuntimeError
    cluster = None
    own = True
    with _Signals() as sig:
        if not isinstance(scheduler, str):          # a dask.distributed.Client given by the caller
            client, own = scheduler, False
        elif scheduler == "local":
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(scheduler)
        by_key = {}
        try:
            futs = []
            for t in tasks:
                f = client.submit(run_task, t, key=f"run-{t['run_id']}", pure=False)
                by_key[f.key] = t
                futs.append(f)
            left = set(f.key for f in futs)
            ac = as_completed(futs)
            while left and sig.stop is None:
                batch = ac.next_batch(block=False)
                if not batch:
                    time.sleep(0.2)
                    continue
                for fut in batch:
                    left.discard(fut.key)
                    try:
                        handle(fut.result())
                    except KilledWorker as exc:
                        crashed(by_key[fut.key], {"pid": None, "signal": None, "signal_name": None, "exit_code": None,
                                                  "note": f"dask KilledWorker: {exc}"})
                    fut.release()
            if sig.stop is not None:
                for f in futs:
                    if f.key in left:
                        f.cancel()
                return sig.stop, len(left)
            return None, 0
        finally:
            if own:
                client.close()
            if cluster is not None:
                cluster.close()
