"""Physics in blocks (issue 15, item 5): the simulation's Python work between physics steps
(thruster faults from the schedule, the world's disturbance and sensor updates, contact
events, the log-rate record) is done at block boundaries, and the steps between run in one
``Plant.step`` call. The same runs stepped one sub-step at a time (as before) give the same
states, events and contacts to the bit: a run with vessel contacts (event times to the
step), the field plant (disturbances and sensors every 0.1 s) with a thruster fault at a
time that is not a block boundary, and an open-loop replay."""

from __future__ import annotations

import numpy as np
import pytest

from testbed.resources import scenarios_dir
from testbed.sim.observers import TraceRecorder
from testbed.sim.simulation import Simulation


def _run(name, overrides, per_step: bool, monkeypatch):
    if per_step:
        monkeypatch.setattr(Simulation, "_physics_block", lambda self, limit: self._physics_step(1))
    tr = TraceRecorder()
    sim = Simulation.from_scenario(name, overrides=overrides, observers=[tr])
    sim.run()
    monkeypatch.undo()
    events = [(e.t, e.level, e.name, e.message) for e in sim.events]
    contacts = [(c.t_start, c.t_end, c.body_a, c.body_b, c.impulse, c.peak_force, c.max_penetration)
                for c in sim.plant.contacts.events]
    return sim, tr.arrays(), events, contacts


CASES = {
    # a formation change whose crossing pair touches when the planners trust the shared
    # predictions (neighbour margin none), with no consistency bound and the heading hold before
    # stop 25: 2 vessel contacts in the first 57 s
    "contacts": (str(scenarios_dir() / "campaign_failures" / "campaign_0005.yaml"),
                 ["timing.duration=57", "guidance.agent.neighbour_margin=none",
                  "guidance.local_planner.plan_consistency=0",
                  "guidance.local_planner.heading_max_turn=1.5707963267948966",
                  "guidance.local_planner.heading_min_step=0.02",
                  "guidance.local_planner.heading_follow_reference=false"]),
    "field_fault": ("fault_thruster", ["timing.duration=12",
                                       "plant.thruster_faults=[{t: 5.013, vessel: follower1, thruster: 1, kind: dead}]"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_blocks_give_the_per_step_run_to_the_bit(case, monkeypatch):
    name, ov = CASES[case]
    sim_b, tr_b, ev_b, con_b = _run(name, ov, False, monkeypatch)
    sim_s, tr_s, ev_s, con_s = _run(name, ov, True, monkeypatch)
    assert sim_b.status == sim_s.status == "ok"
    assert sim_b._n_steps == sim_s._n_steps
    assert ev_b == ev_s
    assert con_b == con_s
    for n in tr_s:
        for k in ("t", "eta", "nu", "u"):
            np.testing.assert_array_equal(tr_b[n][k], tr_s[n][k])
    if case == "contacts":
        assert con_b, "the case must have contacts"
        dt = sim_b.physics_dt
        for (t, _, name, _), c in zip([e for e in ev_b if e[2].startswith("contact_")], con_b):
            assert abs(t - (c[0] + dt)) < 1e-9      # emitted after the step it started in
    else:
        assert any(e[2] == "thruster_fault" and abs(e[0] - 5.016) < 1e-9 for e in ev_b), ev_b


def test_open_loop_replay_in_blocks_is_the_per_step_replay(monkeypatch):
    def replay(per_step):
        if per_step:
            monkeypatch.setattr(Simulation, "_physics_block", lambda self, limit: self._physics_step(1))
        sim = Simulation.from_scenario("E2", overrides=["timing.duration=5"])
        sim.reset()
        rng = np.random.default_rng(1)
        for _ in range(20):
            for n in sim.names:
                sim.set_thrust(n, rng.uniform(-10, 10, 4))
            sim.advance_open_loop(0.25)
        monkeypatch.undo()
        return {n: sim.vessel_state(n) for n in sim.names}, sim.time

    a, ta = replay(False)
    b, tb = replay(True)
    assert ta == tb
    for n in a:
        np.testing.assert_array_equal(a[n][0], b[n][0])
        np.testing.assert_array_equal(a[n][1], b[n][1])
