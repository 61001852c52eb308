"""Agents stepped in threads (``Simulation(agent_threads=N)``, ``testbed run --agent-threads``):
the agents of a control instant are independent, so the run is the same as in turn, bit for
bit: every vessel's state at every control instant, every event, every thrust command, on
a nominal 5-vessel formation with MILP solves on every vessel and on a field-plant run with
sensors, the EKF and the integrity filter."""

from __future__ import annotations

import numpy as np
import pytest

from testbed.bench.loop import formation_scenario
from testbed.scenario.schema import load
from testbed.sim.simulation import Simulation


def _trace(sc, text, threads):
    sim = Simulation(sc, text, agent_threads=threads)
    sim.reset()
    states, thrust = [], []
    while not sim.done:
        sim.step()
        states.append(np.concatenate([np.concatenate(v) for v in sim.states().values()]))
        thrust.append(np.concatenate([sim._commands[n][0] for n in sim.names]))
    events = [(e.t, e.level, e.name, e.message) for e in sim.events]
    counters = {n: dict(a.local_planner.counters) for n, a in sim.agents.items() if a.local_planner is not None}
    return np.array(states), np.array(thrust), events, counters, sim.status


@pytest.mark.parametrize("case", ["formation5", "field"])
def test_threaded_agents_give_the_same_run(case):
    if case == "formation5":
        sc, text = formation_scenario(5, 20.0)
    else:
        sc, text = load("fault_gnss_dropout", ["timing.duration=20", "plant.sensors.gnss_dropouts=[[8.0, 14.0]]",
                                               "outputs.mcap=false"])
    a = _trace(sc, text, 1)
    b = _trace(sc, text, 3)
    assert a[4] == b[4] == "ok"
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2] == b[2]
    assert a[3] == b[3]
    # the case has MILP solves (not only the reference-feasible shortcut)
    assert sum(v for c in a[3].values() for k, v in c.items() if "reference feasible" not in k) > 0


def test_agent_threads_validation():
    sc, text = formation_scenario(3, 5.0)
    for bad in (0, 65, 2.5, True):
        with pytest.raises(ValueError, match="agent_threads"):
            Simulation(sc, text, agent_threads=bad)
    sc2, text2 = load("S3", ["plant.compute_in_the_loop=true"])
    with pytest.raises(ValueError, match="compute_in_the_loop"):
        Simulation(sc2, text2, agent_threads=2)


def test_close_releases_the_threads_and_the_run_goes_on():
    import threading

    sc, text = formation_scenario(3, 6.0)
    sim = Simulation(sc, text, agent_threads=2)
    sim.reset()
    for _ in range(3):
        sim.step()
    assert any(t.name.startswith("agent") for t in threading.enumerate())
    sim.close()
    assert not any(t.name.startswith("agent") and t.is_alive() for t in threading.enumerate())
    while not sim.done:            # a new pool on demand
        sim.step()
    sim.close()
    assert sim.status == "ok"
