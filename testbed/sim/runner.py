"""Whole runs: a scenario to its end on a :class:`~testbed.sim.simulation.Simulation` with
the standard observers, and the outputs (run.mcap, kpis.json, plots). ``testbed run``,
``rerun``, ``reproduce``, sweeps and the regression set go through :func:`run_scenario`.

SIGINT/SIGTERM end the loop at the next control instant and close the log cleanly (status
"interrupted"); a diverging plant ends the run with status "plant_diverged" (non-zero
exit); a failing solver is logged and its fallback used.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from testbed.scenario.schema import Scenario
from testbed.sim.build import build_agents, vessel_params_for  # noqa: F401  (re-exported)
from testbed.sim.observers import KpiObserver, ProgressBar, StaleLinkMonitor, TraceRecorder
from testbed.sim.simulation import Simulation


@dataclasses.dataclass
class RunResult:
    status: str                 # "ok", "plant_diverged", "agent_error", "interrupted"
    kpis: dict
    out_dir: Path | None
    traces: dict                # vessel -> dict of arrays (t, eta, nu, u) at the log rate
    events: list

    @property
    def paths(self) -> dict[str, Path]:
        """The files the run wrote: mcap, kpis and the plots (empty without an output folder)."""
        if self.out_dir is None or not Path(self.out_dir).is_dir():
            return {}
        d = Path(self.out_dir)
        out = {k: d / f for k, f in (("mcap", "run.mcap"), ("kpis", "kpis.json")) if (d / f).is_file()}
        out.update({p.stem: p for p in sorted(d.glob("*.png"))})
        return out

    @property
    def exit_code(self) -> int:
        return {"ok": 0, "interrupted": 130}.get(self.status, 1)


def _git_commit() -> str:
    try:
        here = Path(__file__).resolve().parents[2]
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                              timeout=5).stdout.strip() or "unknown"
    except Exception:
        return "unknown"


def package_versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for p in ("mujoco", "dm-control", "numpy", "scipy", "casadi", "osqp", "highspy", "numba",
              "foxglove-sdk", "mcap", "roboat-testbed"):
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            out[p] = "not installed"
    return out


class _Stop:
    """SIGINT/SIGTERM set ``requested`` (the loop ends at the next control instant and the
    log is closed cleanly); the previous handlers come back on exit."""

    def __init__(self):
        self.requested = False
        self._old = {}

    def __enter__(self):
        if threading_main():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handler)
        return self

    def _handler(self, signum, frame):
        self.requested = True

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)


def threading_main() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def run_scenario(sc: Scenario, scenario_yaml: str, out_dir: Path | None, *, progress: bool = False,
                 write_outputs: bool = True, observers=(), controllers: dict | None = None,
                 agent_threads: int = 1) -> RunResult:
    """Run a validated scenario to its end with the standard observers (KPIs, traces, stale
    links, the MCAP log when outputs are written, a progress bar); write kpis.json and
    plots into ``out_dir``. Extra ``observers`` are attached after those. ``agent_threads``:
    :class:`Simulation`'s (the same run; > 1 overlaps the agents' solves)."""
    kpi_obs = KpiObserver()
    traces = TraceRecorder()
    obs = [kpi_obs, traces, StaleLinkMonitor()]
    log = None
    if write_outputs and out_dir is not None and sc.outputs.mcap:
        from testbed.logs.observer import McapObserver

        out_dir.mkdir(parents=True, exist_ok=True)
        log = McapObserver(out_dir / "run.mcap", {"git_commit": _git_commit(),
                                                  **{f"version.{k}": v for k, v in package_versions().items()}})
        obs.append(log)
    if progress:
        obs.append(ProgressBar())
    obs.extend(observers)
    sim = Simulation(sc, scenario_yaml, observers=obs, controllers=controllers, agent_threads=agent_threads)
    try:
        with _Stop() as stop:
            sim.reset()
            status = sim.run(stop=lambda: stop.requested)
        wall = time.perf_counter() - sim.wall_start
        result_kpis = kpi_obs.kpis(sim, status, wall)
        if log is not None:
            log.log_kpis(sim.time, _jsonable(result_kpis))
    finally:
        sim.close()
        if log is not None:
            log.close()
    tr = traces.arrays()
    if write_outputs and out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_json(out_dir / "kpis.json", result_kpis)
        if sc.outputs.plots:
            from testbed.viz.plots import run_plots
            run_plots(sc, sim.canal_map, tr, out_dir)
    return RunResult(status, result_kpis, out_dir, tr, [e.as_dict() for e in sim.events])


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path: Path, obj) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w") as fh:
        json.dump(_jsonable(obj), fh, indent=2)
    os.replace(tmp, path)
