"""``testbed bench live``: the live view's cost with no client connected.

The same scenario run with and without ``--live --pace 0`` (a LiveServer on a free loopback
port, nobody connected), in the same process, interleaved in rounds (the order alternating),
so that the ratio is robust to the load of a shared machine. Reported: the real-time factor
of each run (simulated time over the closed loop's wall time, the KPIs' ``real_time_factor``),
the medians, their ratio and the median of the per-round ratios; the same on the process's
CPU time over the loop (all threads, the server's included: less sensitive to other
processes on the machine); and whether the two modes' KPIs (wall-clock figures aside) are
identical.
"""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

import time

from testbed.logs.live import LiveObserver, LiveServer
from testbed.machine import machine_info
from testbed.scenario.schema import load
from testbed.sim.observers import Observer
from testbed.sim.runner import run_scenario

_TIMING = {"wall_time_s", "real_time_factor"}
_SOLVER_TIMING = {"median_ms", "p99_ms", "max_ms", "total_ms"}


def _results(kpis: dict) -> str:
    """The KPIs without the wall-clock figures, as comparable text (NaN equals NaN)."""
    import json

    out = {k: v for k, v in kpis.items() if k not in _TIMING}
    out["solver"] = {c: {k: v for k, v in s.items() if k not in _SOLVER_TIMING} for c, s in kpis["solver"].items()}
    return json.dumps(out, sort_keys=True, default=str)


class _CpuClock(Observer):
    """CPU time of the process (all threads, the server's included) over the closed loop."""

    def on_start(self, sim) -> None:
        self.t0 = time.process_time()

    def on_finish(self, sim, status: str) -> None:
        self.cpu = time.process_time() - self.t0


def _one(scenario: str, duration: float, live: bool, out: Path) -> tuple[dict, float]:
    sc, text = load(scenario, [f"timing.duration={duration}", f"timing.kpi_warmup={min(10.0, duration / 2)}",
                               "outputs.plots=false"])
    server = None
    clock = _CpuClock()
    observers = [clock]
    try:
        if live:
            server = LiveServer(port=0)
            server.advertise([v.name for v in sc.vessels])
            observers.append(LiveObserver(server, 0.0))
        res = run_scenario(sc, text, out, progress=False, observers=observers)
    finally:
        if server is not None:
            server.close()
    return res.kpis, res.kpis["sim_time_s"] / clock.cpu


def run(scenario: str = "S1", duration: float = 120.0, rounds: int = 5) -> dict:
    rtf = {"plain": [], "live": []}
    cpu_rtf = {"plain": [], "live": []}
    same = True
    ref = None
    with tempfile.TemporaryDirectory() as tmp:
        _one(scenario, min(duration, 10.0), False, Path(tmp) / "warmup")      # imports, JIT caches
        for r in range(rounds):
            for mode in (("plain", "live") if r % 2 == 0 else ("live", "plain")):
                k, c = _one(scenario, duration, mode == "live", Path(tmp) / f"{mode}{r}")
                rtf[mode].append(k["real_time_factor"])
                cpu_rtf[mode].append(c)
                ref = ref or _results(k)
                same = same and _results(k) == ref
    med = {m: statistics.median(v) for m, v in rtf.items()}
    cmed = {m: statistics.median(v) for m, v in cpu_rtf.items()}
    pairs = [a / b for a, b in zip(rtf["live"], rtf["plain"])]
    return {"scenario": scenario, "duration_s": duration, "rounds": rounds, "real_time_factor": rtf,
            "median": med, "live_over_plain": med["live"] / med["plain"],
            "paired_ratio_median": statistics.median(pairs),
            "cpu_real_time_factor": cpu_rtf, "cpu_median": cmed, "cpu_live_over_plain": cmed["live"] / cmed["plain"],
            "kpis_identical": same, "machine": machine_info()}
