"""A failing controller or agent never loses a run: a raising controller is a failed solve
with the zero-thrust fallback (logged); an agent that raises ends the run cleanly with
status agent_error, the log closed and the KPIs written."""

import json

import numpy as np
import pytest

from controllers.protocol import ControlOutput, Diagnostics
from testbed.logs.log_reader import read_run
from testbed.scenario.schema import load
from testbed.sim.runner import run_scenario
from testbed.sim.simulation import Simulation


class RaisesSometimes:
    name = "flaky"
    horizon = 4
    ts = 0.5

    def __init__(self):
        self.calls = 0

    def reset(self):
        self.calls = 0

    def compute(self, obs, reference):
        self.calls += 1
        if self.calls % 3 == 0:
            raise RuntimeError("boom")
        if self.calls % 5 == 0:
            return ControlOutput(u=np.zeros(3), diagnostics=Diagnostics())      # wrong shape
        return ControlOutput(u=np.full(4, 2.0), diagnostics=Diagnostics())


def test_a_raising_controller_is_a_failed_solve_not_a_crash():
    sc, text = load("S4", ["timing.duration=10"])
    sim = Simulation(sc, text, controllers={"follower1": RaisesSometimes()})
    sim.run()
    assert sim.status == "ok" and sim.k == 20
    fb = [e for e in sim.events if e.name == "fallback" and e.message.startswith("follower1/flaky")]
    # calls 3, 6, ..., 18 raise (6 of 20); calls 5, 10, 20 return the wrong shape (3)
    assert len(fb) == 9
    assert any("RuntimeError: boom" in e.message for e in fb)
    assert any("shape (3,)" in e.message for e in fb)


class BrokenAgent:
    vessel_id = "follower1"

    def __init__(self):
        self.n = 0

    def step(self, obs, messages, t):
        self.n += 1
        if self.n > 4:
            raise KeyError("guidance bug")
        return _zero_output(t)


def _zero_output(t):
    from controllers.protocol import AgentOutput

    ref = np.zeros((5, 3))
    return AgentOutput(u=np.zeros(4), message=None, reference=ref, global_reference=ref, diagnostics={})


def test_an_agent_that_raises_ends_the_run_cleanly(tmp_path):
    sc, text = load("S4", ["timing.duration=10"])
    from testbed.logs.observer import McapObserver
    from testbed.sim.observers import KpiObserver

    kpi, log = KpiObserver(), McapObserver(tmp_path / "run.mcap")
    sim = Simulation(sc, text, observers=[kpi, log], agents={"follower1": BrokenAgent()})
    sim.run()
    log.close()
    assert sim.status == "agent_error"
    assert sim.time == pytest.approx(2.0, abs=1e-9)   # 4 good periods, the 5th call raised at t = 2 s
    ev = [e for e in sim.events if e.name == "agent_error"]
    assert len(ev) == 1 and "KeyError" in ev[0].message and ev[0].t == pytest.approx(2.0, abs=1e-9)
    rec = read_run(tmp_path / "run.mcap")
    assert rec.complete and "agent_error" in [e.name for e in rec.events]


def test_run_scenario_writes_kpis_for_a_run_ended_by_an_agent_error(tmp_path, monkeypatch):
    import testbed.sim.build as build

    orig = build.build_agents

    def patched(*a, **k):
        agents = orig(*a, **k)
        agents["follower1"].guidance.reference = lambda *x, **y: (_ for _ in ()).throw(ValueError("bad ref"))
        return agents
    monkeypatch.setattr("testbed.sim.simulation.build_agents", patched)
    sc, text = load("S4", ["timing.duration=10"])
    res = run_scenario(sc, text, tmp_path / "o")
    assert res.status == "agent_error" and res.exit_code == 1
    k = json.loads((tmp_path / "o" / "kpis.json").read_text())
    assert k["status"] == "agent_error" and k["sim_time_s"] == 0.0
    assert read_run(tmp_path / "o" / "run.mcap").complete
