"""Thruster-fault accommodation (controllers.fault_tolerance): the controller's wrench
re-allocated onto the thrusters that work, once the vessel is told of a fault."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.allocation import wrench_box
from controllers.fault_tolerance import WRENCH_WEIGHT, reallocate, reduced_box_scale
from controllers.fossen import FossenParams
from controllers.protocol import ThrusterStatus
from testbed.sim.simulation import Simulation

P = FossenParams(m11=12.0, m22=24.0, m33=1.5, Xu=3.0, Yv=5.0, Nr=1.0, a=0.9, b=0.45,   # eq. (32) geometry
                 thrust_min=-20.0, thrust_max=20.0)


def _status(eff, held=(np.nan,) * 4):
    return ThrusterStatus(0.0, np.asarray(eff, float), np.asarray(held, float))


def test_all_working_leaves_the_thrust_bit_identical():
    rng = np.random.default_rng(0)
    for _ in range(50):
        u = rng.uniform(-20, 20, 4)
        cmd, produced, res = reallocate(P, u, ThrusterStatus.working())
        assert cmd is u or np.array_equal(cmd, u)
        np.testing.assert_array_equal(produced, u)
        assert np.all(res == 0)
        cmd, _, _ = reallocate(P, u, None)
        np.testing.assert_array_equal(cmd, u)


@pytest.mark.parametrize("dead", [0, 1, 2, 3])
def test_one_dead_thruster_delivers_every_reachable_wrench_exactly(dead):
    """With one thruster of four out, the other three's 3 x 3 map is invertible: a wrench
    they can reach is delivered to 1e-6 N, the dead one is commanded 0 and the bounds hold."""
    rng = np.random.default_rng(1 + dead)
    eff = np.ones(4)
    eff[dead] = 0.0
    n_ok = 0
    for _ in range(200):
        u = rng.uniform(-8, 8, 4)
        tau = P.B @ u
        # reachable by the other three within +-20 N?
        keep = [i for i in range(4) if i != dead]
        x = np.linalg.solve(P.B[:, keep], tau)
        cmd, produced, res = reallocate(P, u, _status(eff))
        assert cmd[dead] == 0.0 and produced[dead] == 0.0
        assert np.all(cmd >= -20.0 - 1e-12) and np.all(cmd <= 20.0 + 1e-12)
        np.testing.assert_allclose(P.B @ produced + res, tau, atol=1e-9)
        if np.all(np.abs(x) <= 20.0):
            n_ok += 1
            np.testing.assert_allclose(P.B @ produced, tau, atol=1e-6)
            np.testing.assert_allclose(cmd[keep], x, atol=1e-5)
    assert n_ok > 100


def test_an_unreachable_wrench_is_missed_by_the_least_weighted_error():
    """Outside the working thrusters' range the weighted wrench error is the least any
    command within the bounds gives (checked against 20 000 random feasible commands)."""
    rng = np.random.default_rng(7)
    eff = np.array([0.0, 1.0, 1.0, 1.0])
    W = np.diag(WRENCH_WEIGHT)
    for _ in range(5):
        u = rng.uniform(-20, 20, 4)
        u[:2] = np.sign(u[:2]) * 20.0                 # a big surge demand on both aft thrusters
        cmd, produced, res = reallocate(P, u, _status(eff))
        best = res @ W @ res
        assert best > 1.0                             # really unreachable
        trial = rng.uniform(-20, 20, (20000, 4))
        trial[:, 0] = 0.0
        err = (P.B @ u)[None, :] - trial @ P.B.T
        assert np.min(np.einsum("ij,jk,ik->i", err, W, err)) >= best - 1e-6


def test_stuck_and_weak_thrusters_are_accounted_for():
    """A stuck thruster's held force is subtracted from the demand; a weak one (gain 0.4)
    is commanded 1 / 0.4 as much: the produced wrench is the controller's, where reachable."""
    u = np.array([6.0, 4.0, -2.0, 3.0])
    tau = P.B @ u
    cmd, produced, res = reallocate(P, u, _status([1, 1, 0, 1], [np.nan, np.nan, 7.5, np.nan]))
    assert produced[2] == 7.5 and cmd[2] == 0.0
    np.testing.assert_allclose(P.B @ produced, tau, atol=1e-6)
    cmd, produced, res = reallocate(P, u, _status([1, 1, 1, 0.4]))
    np.testing.assert_allclose(P.B @ produced, tau, atol=1e-6)
    np.testing.assert_allclose(produced[3], 0.4 * cmd[3])


@pytest.mark.parametrize("eff, held", [
    ([0, 1, 1, 1], [np.nan] * 4), ([1, 1, 0, 1], [np.nan] * 4), ([1, 1, 1, 0.3], [np.nan] * 4),
    ([1, 1, 0, 1], [np.nan, np.nan, 10.0, np.nan]), ([1, 0, 1, 1], [np.nan, -6.0, np.nan, np.nan])])
def test_the_reduced_wrench_box_is_reachable_and_tight(eff, held):
    """Every corner of the scaled box is a wrench the working thrusters produce within
    their limits (re-allocation residual < 1e-6); 1 % more on any axis that was cut leaves
    some corner out of reach."""
    lo, hi = wrench_box(P, 0.3)
    st = _status(eff, held)
    k = reduced_box_scale(P, st, hi)
    assert np.all(k > 0.1) and np.all(k <= 1.0) and np.any(k < 1.0)
    signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)
    Binv = np.linalg.pinv(P.B)

    def worst(scale):
        out = 0.0
        for sg in signs:
            tau = sg * scale * hi
            _, produced, _ = reallocate(P, Binv @ tau, st)    # any u with B u = tau
            out = max(out, float(np.abs(P.B @ produced - tau).max()))
        return out
    assert worst(k) < 1e-6
    for ax in np.flatnonzero(k < 1.0 - 1e-9):
        k2 = k.copy()
        k2[ax] *= 1.01
        assert worst(k2) > 1e-4, ax


def test_all_working_leaves_the_box_as_it_is():
    _, hi = wrench_box(P, 0.3)
    np.testing.assert_array_equal(reduced_box_scale(P, ThrusterStatus.working(), hi), np.ones(3))
    # two dead: the other two span two directions only; the box is left as it is
    np.testing.assert_array_equal(reduced_box_scale(P, _status([0, 1, 0, 1]), hi), np.ones(3))


def test_bad_reports_are_refused():
    with pytest.raises(ValueError, match="effectiveness"):
        ThrusterStatus(0.0, np.array([1.0, -1.0, 1.0, 1.0]), np.full(4, np.nan))
    with pytest.raises(ValueError, match="held"):
        ThrusterStatus(0.0, np.ones(4), np.ones(3))


class _Track:
    """One-step error of a vessel's shared prediction: its true position at each control
    instant against the position its previous message predicted for that instant, m (what
    the other vessels' planners measure of it)."""

    def __init__(self, sim, vessel):
        self.sim, self.vessel, self.prev, self.t, self.err, self.u1 = sim, vessel, None, [], [], []
        self.missed = []

    def record(self):
        t = self.sim.time
        eta, _ = self.sim.vessel_state(self.vessel)
        if self.prev is not None:
            self.t.append(t)
            self.err.append(float(np.hypot(*(eta[:2] - self.prev[1]))))
        out = self.sim.last_outputs[self.vessel]
        self.prev = np.asarray(out.message.predicted)
        d = out.diagnostics.get("reallocation")
        if d is not None:                 # "... force missed X N, moment missed Y N m"
            self.missed.append(float(d.status.split("force missed ")[1].split(" N")[0]))
        self.u1.append((t, float(out.u[0])))


def _fault_run(report_delay):
    sim = Simulation.from_scenario("fault_thruster", [
        "timing.duration=95", f"plant.thruster_faults.0.report_delay={report_delay}"])
    sim.reset()
    tr = _Track(sim, "follower1")
    while not sim.done:
        sim.control()
        tr.record()
        sim.advance()
    return sim, tr


def test_a_reported_dead_thruster_is_accommodated_in_the_closed_loop():
    """fault_thruster (field plant): follower1's port surge thruster dies at 60 s. Told at
    60.5 s, its agent sends nothing to that thruster and steers with the other three. The
    error of its shared predictions over 61-95 s (what the others' planners measure of it)
    is then well under that of the vessel never told: its FL-MPC plans within the reduced
    wrench box, so the re-allocation delivers every demand (missed force < 0.01 N).
    Measured at the scenario's seed: RMS 0.10 m against 0.47 m, largest 0.23 m against
    1.44 m (re-allocation without the box: 0.26 m and 0.66 m); the one not told touches the
    moored boat at 84.1 s, the one told does not."""
    sim, tr = _fault_run(0.5)
    silent, tr_s = _fault_run("null")
    ev = [(e.t, e.message) for e in sim.events if e.name == "thruster_report"]
    assert len(ev) == 1 and abs(ev[0][0] - 60.5) < 1e-9 and "follower1" in ev[0][1]
    assert not [e for e in silent.events if e.name == "thruster_report"]
    assert all(u == 0.0 for t, u in tr.u1 if t >= 60.5 - 1e-9)
    assert any(u != 0.0 for t, u in tr_s.u1 if t >= 60.5)       # the unaware vessel still asks
    t, e = np.asarray(tr.t), np.asarray(tr.err)
    e_s = np.asarray(tr_s.err)
    np.testing.assert_array_equal(e[t < 60.0], e_s[t < 60.0])   # same run before the fault
    win = t >= 61.0
    rms, rms_s = np.sqrt(np.mean(e[win] ** 2)), np.sqrt(np.mean(e_s[win] ** 2))
    assert rms < 0.4 * rms_s, (rms, rms_s)
    assert e[win].max() < 0.4 * e_s[win].max(), (e[win].max(), e_s[win].max())
    assert len(tr.missed) >= 60 and max(tr.missed) < 0.01, max(tr.missed)
    assert not sim.plant.contacts.events


class _Nav:
    """Stands in for the agent's navigation filter: records the thrust it is told."""

    def __init__(self):
        self.told = []

    def commanded(self, u):
        self.told.append(np.asarray(u, float).copy())


def _agent(accommodate=True):
    from conftest import ROOT
    from controllers.agent import AgentSettings
    from controllers.registry import make_agent

    params = FossenParams.from_yaml(ROOT / "models" / "roboat" / "params.yaml")
    return make_agent("A", "flmpc", params, route={"waypoints": [[0.0, 0.0], [50.0, 0.0]], "speed": 0.5},
                      local_planner=False, agent_settings=AgentSettings(fault_accommodation=accommodate))


def test_the_agent_re_allocates_its_controllers_thrust_and_tells_its_filter():
    """One agent step after a report of u1 dead: u1 is commanded 0, the wrench is the one
    its controller (told too: the reduced box) asked for, and the diagnostics say so. With
    fault_accommodation off the thrust is the unaware controller's, and a thrust set from
    outside (``commanded``) reaches the filter as the thrusters produce it."""
    from controllers.protocol import Observation

    obs = Observation(0.0, np.array([0.0, 0.0, 0.3]), np.array([0.2, 0.0, 0.0]))
    st = _status([0, 1, 1, 1])
    fresh = _agent().step(obs, [], 0.0)
    a = _agent()
    a.thruster_status(st)
    out = a.step(obs, [], 0.0)
    assert out.u[0] == 0.0 and "reallocation" in out.diagnostics
    assert "force missed 0.00 N" in out.diagnostics["reallocation"].status
    off = _agent(accommodate=False)
    off.thruster_status(st)
    out_off = off.step(obs, [], 0.0)
    np.testing.assert_array_equal(out_off.u, fresh.u)          # as if never told
    assert "reallocation" not in out_off.diagnostics
    assert not np.allclose(out.u, fresh.u)
    # a reset forgets the report
    a.reset()
    np.testing.assert_array_equal(a.step(obs, [], 0.0).u, fresh.u)
    # the filter is told what the thrusters produce
    b = _agent()
    b.navigation = _Nav()
    b.thruster_status(_status([0, 1, 0.5, 1], [np.nan, np.nan, np.nan, np.nan]))
    b.commanded(np.array([4.0, 3.0, 2.0, 1.0]))
    np.testing.assert_array_equal(b.navigation.told[-1], [0.0, 3.0, 1.0, 1.0])
