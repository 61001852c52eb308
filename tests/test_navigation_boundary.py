"""Navigation belongs to the agent: with sensors on, the testbed hands an agent only
measurements, and the agent's EKF runs on the thrust it *commanded*. So the filter cannot
know of a thruster fault except through the measurements."""

import re

import numpy as np
import pytest
import yaml

from controllers.protocol import Measurements, Observation
from testbed.scenario.schema import load
from testbed.sim.observers import Observer
from testbed.sim.simulation import Simulation


class EstimateError(Observer):
    """Per control instant: |p_hat - p| (m) of one vessel, from the agent's own estimate."""

    def __init__(self, vessel):
        self.vessel = vessel
        self.t, self.err = [], []

    def on_vessel_control(self, sim, t, name, out, u, solve_s):
        if name == self.vessel:
            assert out.estimate is not None
            eta, _ = sim.vessel_state(name)
            self.t.append(t)
            self.err.append(float(np.linalg.norm(out.estimate.eta[:2] - eta[:2])))


def _one_vessel(tmp_path, fault: bool, ekf=None, duration=60.0, report_delay=None):
    """One PI vessel in open water on a straight line, RTK GNSS + compass + gyro, thruster
    dynamics; thruster 1 dies at t = 20 s when ``fault``, a fault the vessel is never told
    about unless ``report_delay`` (s) is given."""
    doc = {
        "name": "nav_fault", "map": {"name": "open_water"},
        "route": {"waypoints": [[0.0, 0.0], [200.0, 0.0]], "speed": 0.5},
        "vessels": [{"name": "boat", "role": "leader", "controller": {"name": "pi"}, "local_planner": False}],
        "timing": {"duration": duration, "kpi_warmup": 0.0},
        "plant": {"thrusters": {}, "sensors": {"gnss": "rtk", "ekf": ekf or {}},
                  "thruster_faults": ([{"t": 20.0, "vessel": "boat", "thruster": 1, "kind": "dead",
                                        "report_delay": report_delay}]
                                      if fault else [])},
        "outputs": {"mcap": False, "plots": False}, "seed": 3,
    }
    path = tmp_path / f"nav_{fault}_{report_delay}.yaml"
    path.write_text(yaml.safe_dump(doc))
    rec = EstimateError("boat")
    sim = Simulation.from_scenario(str(path), observers=[rec])
    sim.run()
    assert sim.status == "ok"
    return np.asarray(rec.t), np.asarray(rec.err)


def test_filter_does_not_know_of_a_dead_thruster(tmp_path):
    """The EKF with a disturbance state (the option that lets measurements correct a model
    error): the dead thruster is a force the filter's model does not have, so the estimate
    drifts off until the GNSS readings have taught the filter that force."""
    ekf = {"estimate_disturbance": True}
    t, e_fault = _one_vessel(tmp_path, True, ekf)
    t2, e_ok = _one_vessel(tmp_path, False, ekf)
    np.testing.assert_array_equal(t, t2)
    before = (t >= 10) & (t < 20)
    # before the fault the two runs are the same run
    np.testing.assert_array_equal(e_fault[t < 20], e_ok[t < 20])
    base = e_ok[t >= 10].max()                    # the filter's level without a fault (~2 cm)
    assert base < 0.05
    # the error grows after the fault: peak within 10 s, at least 4x the no-fault level
    # (measured: ~0.2 m against ~0.02 m); a filter fed the true thrust would stay at the base
    win = (t >= 20) & (t < 30)
    assert e_fault[win].max() > 4.0 * base
    assert e_fault[win].max() > 4.0 * e_fault[before].max()
    # the measurements correct it: over the last 10 s (30-40 s after the fault) back within
    # 1.5x the no-fault level + 1 cm (measured: 0.066 m at 40 s, 0.005 m at 60 s)
    assert e_fault[t >= 50].max() < 1.5 * base + 0.01
    assert e_fault[t >= 50].mean() < 0.25 * e_fault[win].max()


def test_default_filter_is_biased_by_a_dead_thruster(tmp_path):
    """The default EKF (no disturbance state) has no way to learn the missing force: with
    the thruster dead its position estimate stays off by decimetres despite 1 cm RTK GNSS,
    a model-mismatch effect the testbed shows because the filter is fed commanded thrust."""
    t, e_fault = _one_vessel(tmp_path, True, duration=40.0)
    t2, e_ok = _one_vessel(tmp_path, False, duration=40.0)
    assert e_ok[t >= 10].max() < 0.05
    assert e_fault[(t >= 25) & (t < 40)].max() > 0.2     # measured ~0.5 m


def test_a_reported_dead_thruster_is_known_to_the_filter(tmp_path):
    """Told of the dead thruster (its motor driver's report, 0.5 s after the fault), the
    agent re-allocates onto the other three and feeds its filter the thrust they produce:
    the estimate stays at the no-fault level where the unreported fault costs decimetres
    (test above)."""
    t, e_rep = _one_vessel(tmp_path, True, duration=40.0, report_delay=0.5)
    t2, e_ok = _one_vessel(tmp_path, False, duration=40.0)
    t3, e_sil = _one_vessel(tmp_path, True, duration=40.0)
    base = e_ok[t2 >= 10].max()
    after = (t >= 21) & (t < 40)                    # from 0.5 s after the report
    assert e_sil[after].max() > 0.2                 # the silent fault (measured ~0.5 m)
    # reported: within 2x the no-fault level + 1 cm
    assert e_rep[after].max() < 2.0 * base + 0.01, (e_rep[after].max(), base)


def test_agents_with_sensors_get_measurements_only(tmp_path):
    """The object an agent receives with sensors on is a Measurements (no true pose or
    thrust in it); without sensors, the true state."""
    seen = {}

    sim = Simulation.from_scenario("S4", ["timing.duration=5", "plant.fidelity=field"])
    sim.reset()
    for name, agent in sim.agents.items():
        orig = agent.step

        def spy(obs, msgs, t, _orig=orig, _n=name):
            seen.setdefault(_n, []).append(obs)
            return _orig(obs, msgs, t)
        agent.step = spy
    sim.run()
    assert set(seen) == set(sim.names)
    for n, items in seen.items():
        assert all(isinstance(o, Measurements) for o in items)
        fields = {f for o in items for f in vars(o)}
        assert fields == {"t", "batches"}
        # every reading is a sensor reading: gnss / heading / gyro, no state or thrust
        kinds = {m.kind for o in items for _, b in o.batches for m in b}
        assert kinds <= {"gnss", "heading", "gyro"} and "gnss" in kinds

    sim = Simulation.from_scenario("S4", ["timing.duration=2"])
    sim.reset()
    sim.control()
    # nominal plant: the observation is the true state
    obs = sim.observation("leader", sim.time)
    assert isinstance(obs, Observation)
    eta, nu = sim.vessel_state("leader")
    np.testing.assert_array_equal(obs.eta, eta)


def test_gnss_dropout_events_report_the_agents_filter_sigma(tmp_path):
    sc, text = load("fault_gnss_dropout", ["plant.sensors.gnss_dropouts=[[8.0, 14.0]]", "timing.duration=16"])
    sim = Simulation(sc, text)
    sim.run()
    ev = {e.name: e for e in sim.events}
    sig = {k: [float(x) for x in re.findall(r"([0-9.]+) m", ev[k].message)] for k in
           ("gnss_dropout_start", "gnss_dropout_end")}
    assert len(sig["gnss_dropout_start"]) == 3 == len(sig["gnss_dropout_end"])
    # 6 s of dead reckoning: every vessel's position sigma has grown at least 3-fold
    assert all(b > 3 * a for a, b in zip(sig["gnss_dropout_start"], sig["gnss_dropout_end"]))


def test_the_log_holds_estimate_and_truth_side_by_side(tmp_path):
    from testbed.logs.log_reader import read_run
    from testbed.sim.runner import run_scenario

    sc, text = load("S4", ["timing.duration=6", "plant.fidelity=field"])
    res = run_scenario(sc, text, tmp_path / "f")
    rec = read_run(tmp_path / "f" / "run.mcap")
    for v in sc.vessels:
        est = rec.json_messages[f"/{v.name}/estimate"]
        assert rec.schema_names[f"/{v.name}/estimate"] == "testbed.Estimate"
        assert len(est) == 12                                  # every control instant of 6 s
        st = rec.states[v.name]
        # the estimate at t against the true state logged at the same t: close, not equal
        for m in est[1:]:
            k = int(np.argmin(np.abs(st["t"] - m["t"])))
            assert abs(st["t"][k] - m["t"]) < 1e-6
            d = np.hypot(m["x"] - st["x"][k], m["y"] - st["y"][k])
            assert 0.0 < d < 0.2                                # RTK GNSS: centimetres
    assert res.status == "ok"
    nom = run_scenario(*load("S4", ["timing.duration=2"]), tmp_path / "n")
    assert not any(t.endswith("/estimate") for t in read_run(tmp_path / "n" / "run.mcap").topics)
    assert nom.status == "ok"
