"""The MCAP run log as an observer of a simulation (testbed/sim/observers.py): states at
the log rate, plans and predictions, solver diagnostics, tracking errors and events per
control instant, the KPIs at the end. The file opens in Foxglove (testbed/logs/run_log.py
has the topics), and a Foxglove layout for it is written beside it
(testbed/logs/layout.py)."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from testbed.sim.observers import Observer


def layout_path_for(mcap_path: str | Path) -> Path:
    """Where the layout of a run log goes: ``layout.json`` beside ``run.mcap`` (else
    ``<stem>.layout.json``)."""
    p = Path(mcap_path)
    return p.with_name("layout.json" if p.stem == "run" else f"{p.stem}.layout.json")


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class McapObserver(Observer):
    """Writes ``path`` (a run.mcap) while the simulation runs; ``metadata`` goes into the
    log's ``run`` metadata record beside the scenario and seed. /events opens with a
    ``run_start`` and ends with a ``run_end`` marker (log only, not simulation events, so
    every log has the topic). Flushed every simulated
    second, so a killed run keeps all but its last second. With ``layout`` (default) the
    Foxglove layout of the run is written beside it (:func:`layout_path_for`) after the
    first control period (for a live view) and again, final, when the log is closed."""

    def __init__(self, path: str | Path, metadata: dict[str, str] | None = None, *, layout: bool = True) -> None:
        self.path = Path(path)
        self.metadata = dict(metadata or {})
        self.log = None
        self.layout = layout
        self._last_flush = 0.0
        self._ref_next: dict[str, list[float]] = {}
        self._bounds = None
        self._layout_written = False

    def on_start(self, sim) -> None:
        from testbed.logs.run_log import RunLog

        if self.log is not None and not self.log.closed:
            self.log.close()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        cmap = sim.canal_map
        pts = [np.asarray(w.points, float).reshape(-1, 2) for w in cmap.walls]
        pts += [np.asarray(o.outline(), float).reshape(-1, 2) for o in cmap.obstacles]
        pts += [np.asarray([[v.initial.x, v.initial.y]]) for v in sim.scenario.vessels]
        allp = np.concatenate(pts)
        self._bounds = (float(allp[:, 0].min()), float(allp[:, 1].min()),
                        float(allp[:, 0].max()), float(allp[:, 1].max()))
        meta = {"scenario": sim.scenario.name, "scenario_yaml": sim.scenario_yaml,
                "seed": str(sim.scenario.seed),
                "map_bounds_ned": json.dumps([round(b, 6) for b in self._bounds]), **self.metadata}
        self.log = RunLog(self.path, metadata=meta, attachments={"model.xml": sim.plant.xml.encode()})
        pp = sim.plant_params
        self.log.static_scene([w.points for w in cmap.walls], [o.outline() for o in cmap.obstacles],
                              {n: (pp[n].hull_length, pp[n].hull_beam, pp[n].hull_height) for n in sim.names})
        sc = sim.scenario
        # log-only markers (not simulation events): every log has /events from its start
        self.log.log_event(0.0, "info", "run_start",
                           f"{sc.name} seed {sc.seed}: {len(sim.names)} vessel(s) ({', '.join(sim.names)}), "
                           f"{sc.plant.fidelity} plant, {sim.n_control} control periods of {sim.control_period:g} s")
        self._last_flush = 0.0
        self._ref_next = {}
        self._layout_written = False
        if self.layout:     # import the layout builder and foxglove.layouts (~60 ms) while setting up
            import foxglove.layouts  # noqa: F401

            import testbed.logs.layout  # noqa: F401

    def on_record(self, sim, t: float) -> None:
        st = sim.states()
        names = sim.names
        self.log.log_vessels(t, names, np.array([st[n][0] for n in names]), np.array([st[n][1] for n in names]),
                             *sim.plant.thrusts(names))

    def on_vessel_control(self, sim, t, name, out, u, solve_s) -> None:
        log = self.log
        for comp, dg in out.diagnostics.items():
            log.log_solver(t, name, comp, {"solve_time_ms": dg.solve_time_s * 1e3,
                                           "iterations": dg.iterations, "status": dg.status,
                                           "fallback": dg.fallback or "", "failed": bool(dg.failed)})
        ref = np.asarray(out.reference)
        gref = np.asarray(out.global_reference)
        pred = out.message.predicted if out.message is not None else ref[:, :2]
        log.log_plan(t, name, ref, pred, gref)
        est = getattr(out, "estimate", None)
        if est is not None:
            log.log_estimate(t, name, est.eta, est.nu, est.position_sigma, est.own_margin)
        # the KPIs' terms (testbed/sim/kpis.py) at this instant, from the true pose
        x, y, psi = sim.vessel_state(name)[0].tolist()
        prev = self._ref_next.get(name)
        ref_next = np.asarray(ref[min(1, len(ref) - 1)], dtype=float).tolist()
        glob_next = np.asarray(gref[min(1, len(gref) - 1)], dtype=float).tolist()
        dx, dy = [ref_next[0] - glob_next[0]], [ref_next[1] - glob_next[1]]
        if prev is not None:
            dx.append(x - prev[0])
            dy.append(y - prev[1])
        dist = np.hypot(dx, dy).tolist()    # guidance error, position error
        if prev is None:
            pos_err = head_err = head_ref = None
        else:
            pos_err, head_err, head_ref = dist[1], _wrap(psi - prev[2]), prev[2]
        log.log_error(t, name, pos_err, head_err, head_ref, dist[0])
        self._ref_next[name] = ref_next

    def on_event(self, sim, event) -> None:
        if self.log is not None:
            self.log.log_event(event.t, event.level, event.name, event.message)

    def on_period_end(self, sim, t: float) -> None:
        if t - self._last_flush >= 1.0 - 1e-9:
            self.log.flush()
            self._last_flush = t
        if self.layout and not self._layout_written:
            self._layout_written = True
            self.write_layout()

    def log_kpis(self, t: float, kpis: dict) -> None:
        self.log.log_kpis(t, kpis)

    def on_finish(self, sim, status: str) -> None:
        # closed by close(), after the KPIs are written
        if self.log is not None:
            self.log.log_event(sim.time, "info" if status == "ok" else "warning", "run_end",
                               f"status {status} at {sim.time:.2f} s")

    def layout_data(self) -> dict:
        """The Foxglove layout (testbed/logs/layout.py) for the channels logged so far."""
        from testbed.logs.layout import layout_for_topics

        return layout_for_topics(self.log.topics, self._bounds)

    def write_layout(self) -> Path | None:
        """Write the Foxglove layout for the channels logged so far (atomically)."""
        if self.log is None:
            return None
        data = self.layout_data()
        path = layout_path_for(self.path)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=2)
            fh.write("\n")
        os.replace(tmp, path)
        return path

    def close(self) -> None:
        if self.log is not None and not self.log.closed:
            if self.layout:
                try:
                    self.write_layout()
                except OSError:
                    pass        # the log matters more than its layout
            self.log.close()
