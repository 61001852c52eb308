"""``testbed bench loop``: what the closed loop costs beyond the physics it drives.

For each case the closed loop runs with the standard observers (KPIs, traces, stale links,
the MCAP log), each part timed in the same run:

* planner: the agents' guidance and MILP local planner (their diagnostics' solve times);
* controller: the low-level controllers (their diagnostics' solve times);
* ekf: the agents' navigation filters (sensors on);
* logging: the MCAP observer's hooks;
* kpis: the KPI, trace and stale-link observers' hooks (separation and clearance included);
* physics: MuJoCo's steps (``Plant.step``);
* world: disturbances and sensor sampling (``Environment.physics_step``);
* other: the rest of the loop (the simulation's own bookkeeping, agents' glue, events).

Then the thrust the loop applied at each control instant is replayed open-loop on a fresh
plant of the same scenario, in the same process (world effects on, no agents, no
observers). The pair is repeated (``repeats``, 3 by default), loop and replay in turn:
``loop_over_physics`` = the least loop wall time / the least replay wall time (``measure``:
on a shared machine the others only ever slow a run down), with the median of the
per-pair ratios and both spreads beside it. ``rtf`` is simulated time over loop wall time;
``physics_rtf`` the replay's.

``agent_threads`` > 1 steps the agents of a control instant concurrently
(:class:`testbed.sim.simulation.Simulation`; the same run): their solves that release the
GIL overlap. The agents' parts (planner, controller, EKF) are then measured in each thread
and overlap in time, so the shares may add up to more than the loop ("other" is then 0).
"""

from __future__ import annotations

import math
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from testbed.machine import machine_info
from testbed.sim.observers import KpiObserver, Observer, StaleLinkMonitor, TraceRecorder
from testbed.sim.simulation import Simulation

PARTS = ("planner", "controller", "ekf", "logging", "kpis", "physics", "world", "other")


class _Timed(Observer):
    """Wraps an observer; adds the time spent in its hooks to ``acc[part]``."""

    def __init__(self, inner: Observer, acc: dict, part: str) -> None:
        self.inner, self.acc, self.part = inner, acc, part
        self.on_start = inner.on_start      # set-up (in reset), outside the loop's wall time
        for hook in ("on_record", "on_messages", "on_vessel_control", "on_event",
                     "on_period_end", "on_finish"):
            setattr(self, hook, self._wrap(getattr(inner, hook)))

    def _wrap(self, fn):
        acc, part = self.acc, self.part

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                acc[part] += time.perf_counter() - t0
        return timed


class _Commands(Observer):
    """The thrust handed to the plant at each control instant, per vessel."""

    def __init__(self) -> None:
        self.u: dict[str, list] = {}

    def on_vessel_control(self, sim, t, name, out, u, solve_s) -> None:
        self.u.setdefault(name, []).append(np.array(u, dtype=float))


class _Solves(Observer):
    """Planner and controller time from the agents' diagnostics."""

    def __init__(self, acc: dict) -> None:
        self.acc = acc

    def on_vessel_control(self, sim, t, name, out, u, solve_s) -> None:
        for comp, dg in out.diagnostics.items():
            part = "planner" if comp in ("guidance", "milp") else "controller"
            self.acc[part] += dg.solve_time_s


_ACC_LOCK = threading.Lock()
"""Guards the sums of methods that run in the agents' threads (``agent_threads`` > 1: the EKF)."""


def _time_method(obj, attr: str, acc: dict, part: str) -> None:
    fn = getattr(obj, attr)

    def timed(*a, **k):
        t0 = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            dt = time.perf_counter() - t0
            with _ACC_LOCK:
                acc[part] += dt
    setattr(obj, attr, timed)


def formation_scenario(n: int = 10, duration: float = 60.0) -> tuple:
    """A leader and n - 1 FL-MPC followers in open water on a straight 400 m route: rows of
    two at headways 5, 10, ... s and offsets +-2 m."""
    from testbed.scenario.schema import Scenario

    import yaml

    vessels = [{"name": "leader", "role": "leader", "controller": {"name": "flmpc"},
                "initial": {"x": 0.0, "y": 0.0, "psi": 0.0}}]
    for i in range(1, n):
        row, off = (i + 1) // 2, (2.0 if i % 2 else -2.0)
        vessels.append({"name": f"follower{i}", "role": "follower", "controller": {"name": "flmpc"},
                        "initial": {"x": -6.0 * row, "y": off, "psi": 0.0},
                        "formation": {"headway": 5.0 * row, "offset": off}})
    doc = {"name": f"formation{n}", "description": f"{n}-vessel formation in open water (bench loop)",
           "map": {"name": "open_water"}, "route": {"waypoints": [[0.0, 0.0], [400.0, 0.0]], "speed": 0.5},
           "vessels": vessels, "timing": {"duration": duration, "kpi_warmup": 0.0}}
    return Scenario.model_validate(doc), yaml.safe_dump(doc, sort_keys=False)


def _loop_once(sc, text: str, agent_threads: int = 1) -> tuple[float, float, dict, dict, str]:
    """One closed loop with its parts timed: (wall s, sim time s, parts s, applied thrust, status)."""
    from testbed.logs.observer import McapObserver

    acc = {p: 0.0 for p in PARTS}
    cmds = _Commands()
    with tempfile.TemporaryDirectory() as td:
        log = McapObserver(Path(td) / "run.mcap")
        observers = [_Timed(KpiObserver(), acc, "kpis"), _Timed(TraceRecorder(), acc, "kpis"),
                     _Timed(StaleLinkMonitor(), acc, "kpis"), _Timed(log, acc, "logging"),
                     _Solves(acc), cmds]
        sim = Simulation(sc, text, observers=observers, agent_threads=agent_threads)
        sim.reset()
        _time_method(sim.plant, "step", acc, "physics")
        _time_method(sim.world, "physics_step", acc, "world")
        for agent in sim.agents.values():
            nav = getattr(agent, "navigation", None)
            if nav is not None:
                _time_method(nav, "observe", acc, "ekf")
        w0 = time.perf_counter()
        while not sim.done:
            sim.step()
        wall = time.perf_counter() - w0
        sim.close()
        log.close()
    # the solve times are measured inside the agents, the EKF inside them too
    acc["other"] = max(0.0, wall - sum(acc[p] for p in PARTS if p != "other"))
    return wall, sim.time, acc, cmds.u, sim.status


def _replay_once(sc, text: str, u: dict, period: float) -> float:
    """Wall time of the open-loop replay of the thrust ``u`` on a fresh plant, s."""
    rep = Simulation(sc, text)
    rep.reset()
    steps = len(next(iter(u.values()))) if u else 0
    w1 = time.perf_counter()
    for k in range(steps):
        for n, us in u.items():
            rep.set_thrust(n, us[k])
        rep.advance_open_loop(period)
    return time.perf_counter() - w1


def measure(sc, text: str, repeats: int = 3, agent_threads: int = 1) -> dict:
    """The closed loop with its parts timed, then the open-loop replay of its thrust, the
    pair ``repeats`` times in turn (loop, replay, loop, replay, ...) so that both see the
    same machine. On a shared machine a run is only ever slowed by others, so the figure
    is the least loop wall time over the least replay wall time (as ``timeit`` takes the
    minimum); the median of the per-pair ratios and each side's spread are reported
    beside it. The shares are those of the fastest loop run."""
    if int(repeats) < 1:
        raise ValueError(f"repeats = {repeats!r}: must be >= 1")
    period = Simulation(sc, text).control_period
    loops, replays = [], []
    for _ in range(int(repeats)):
        loops.append(_loop_once(sc, text, agent_threads))
        replays.append(_replay_once(sc, text, loops[-1][3], period))
    walls = [x[0] for x in loops]
    best = min(range(len(loops)), key=lambda i: walls[i])
    wall, sim_time, acc, _, status = loops[best]
    phys = min(replays)
    ratios = sorted(w / r for w, r in zip(walls, replays) if r > 0)
    return {
        "vessels": len(sc.vessels), "sim_time_s": sim_time, "status": status, "repeats": int(repeats),
        "agent_threads": int(agent_threads),
        "loop_wall_s": wall, "physics_wall_s": phys,
        "loop_over_physics": wall / phys if phys > 0 else math.inf,
        "loop_over_physics_median": ratios[len(ratios) // 2] if ratios else math.inf,
        "loop_wall_spread_s": [min(walls), max(walls)], "physics_wall_spread_s": [min(replays), max(replays)],
        "rtf": sim_time / wall if wall > 0 else math.inf,
        "physics_rtf": sim_time / phys if phys > 0 else math.inf,
        "shares": {p: acc[p] / wall for p in PARTS},
        "seconds": dict(acc),
    }


def run(duration: float = 60.0, cases=("S3", "S2", "E3", "formation10"), repeats: int = 3,
        agent_threads: int = 1) -> dict:
    from testbed.scenario.schema import load

    out = {"duration_s": duration, "repeats": int(repeats), "agent_threads": int(agent_threads),
           "machine": machine_info(), "cases": {}}
    for case in cases:
        if case.startswith("formation"):
            sc, text = formation_scenario(int(case[len("formation"):] or 10), duration)
        else:
            sc, text = load(case, [f"timing.duration={duration}"])
        out["cases"][case] = measure(sc, text, repeats, agent_threads)
    return out
