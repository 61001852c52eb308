"""Agent plumbing: two agents (leader + follower) with the IdealChannel on the design model."""

from pathlib import Path

import numpy as np
import pytest

from controllers.agent import Agent, AgentSettings, resample_prediction
from controllers.comm import IdealChannel
from controllers.fossen import FossenParams, rk4_step, wrap_angle
from controllers.guidance import (FollowerPlanner, FollowerSettings, LeaderPlanner, LocalPlanner,
                                  LocalPlannerSettings, Route)
from controllers.protocol import ControlOutput, Diagnostics, Message, Observation
from controllers.registry import controller_names, lookup, make_agent, make_controller

PARAMS = FossenParams.from_yaml(Path(__file__).resolve().parents[1] / "models/roboat/params.yaml")
TS = 0.5


class StubController:
    """Tiny body-frame PD tracker of reference row 1 (plumbing tests only)."""

    name = "stub"

    def __init__(self, horizon=3, with_prediction=False):
        self.horizon, self.ts, self.with_prediction = horizon, TS, with_prediction
        self.calls = 0

    def reset(self):
        self.calls = 0

    def compute(self, obs, reference):
        self.calls += 1
        assert reference.shape == (self.horizon + 1, 3)
        eta, nu = np.asarray(obs.eta), np.asarray(obs.nu)
        c, s = np.cos(eta[2]), np.sin(eta[2])
        tgt = reference[1]
        e = np.array([c * (tgt[0] - eta[0]) + s * (tgt[1] - eta[1]),
                      -s * (tgt[0] - eta[0]) + c * (tgt[1] - eta[1]),
                      wrap_angle(tgt[2] - eta[2])])
        tau = np.array([20.0, 30.0, 4.0]) * e - np.array([8.0, 12.0, 1.5]) * nu
        u = np.clip(np.linalg.pinv(PARAMS.B) @ tau, PARAMS.thrust_min, PARAMS.thrust_max)
        pred = reference.copy() if self.with_prediction else None
        return ControlOutput(u, Diagnostics(status="ok"), pred)


def _run(agents, x, steps):
    ch = IdealChannel()
    log = {a.vessel_id: [] for a in agents}
    for k in range(steps):
        t = k * TS
        outs = []
        for a in agents:
            obs = Observation(t, x[a.vessel_id][:3].copy(), x[a.vessel_id][3:].copy())
            msgs = ch.receive(a.vessel_id, t)
            assert all(m.vessel_id != a.vessel_id for m in msgs)
            outs.append((a.vessel_id, a.step(obs, msgs, t)))
        for vid, o in outs:
            ch.send(o.message, t)
            x[vid] = rk4_step(x[vid], o.u, PARAMS, TS, substeps=5)
            log[vid].append((t, x[vid].copy(), o))
    return log


def test_two_agents_formation_on_design_model():
    route = Route(np.array([[0.0, 0.0], [200.0, 0.0]]), speed=0.5)
    generous = LocalPlannerSettings(time_limit=60.0)   # results must not depend on CPU speed
    # the leader knows its fleet (as testbed/scenario/build.py makes it): the follower yields
    # to it, so it holds its plan and keeps no extra distance from it (plan_consistency,
    # neighbour margin). Without a fleet map the pair has no order and both keep the extra.
    leader = Agent("L", LeaderPlanner(route, fleets={"F": "L"}, vessel_id="L"), StubController(3, with_prediction=True),
                   LocalPlanner(generous), static_points=np.array([[12.0, 0.4]]))
    follower = Agent("F", FollowerPlanner("L", FollowerSettings(headway=5.0, offset=2.0)),
                     StubController(3), LocalPlanner(generous))
    x = {"L": np.zeros(6), "F": np.array([-2.5, 2.0, 0, 0, 0, 0])}
    log = _run([leader, follower], x, 120)
    tL, xL, oL = log["L"][-1]
    tF, xF, oF = log["F"][-1]
    # the leader sailed ~0.5 m/s along x; the follower sits ~5 s behind, 2 m to starboard
    assert xL[0] == pytest.approx(0.5 * (tL + TS), abs=1.5)   # 120 steps = 60 s at 0.5 m/s
    assert xF[0] == pytest.approx(xL[0] - 2.5, abs=1.0)
    assert xF[1] == pytest.approx(2.0, abs=0.3)
    # the leader's local planner kept d_safe from the object on its route
    dmin = min(np.linalg.norm(o.reference[:, :2] - [12.0, 0.4], axis=1)[1:].min() for _, _, o in log["L"]
               if not o.diagnostics["milp"].failed)
    # the stub controller lags its plan, so the measured position can come inside d_safe and a
    # step may take the documented fallback; the optimised plans keep d_safe
    assert sum(o.diagnostics["milp"].failed for _, _, o in log["L"]) <= 12
    assert dmin >= 1.5 - 1e-4
    # diagnostics per component and the message contents
    assert set(oL.diagnostics) == {"guidance", "milp", "stub"}
    m = oF.message
    assert m.vessel_id == "F" and m.stamp == tF and m.dt == TS
    assert m.predicted.shape == (follower.plan_horizon + 1, 2)
    assert oF.reference.shape == (4, 3) and oF.global_reference.shape == (4, 3)
    # the follower keeps d_safe from the leader's predictions
    for (_, xl, _), (_, xf, _) in zip(log["L"], log["F"]):
        assert np.linalg.norm(xl[:2] - xf[:2]) > 1.0


def test_local_planner_off_tracks_global_reference():
    route = Route(np.array([[0.0, 0.0], [50.0, 0.0]]), speed=0.5)
    a = Agent("L", LeaderPlanner(route), StubController(2), settings=AgentSettings(local_planner=False))
    out = a.step(Observation(0.0, np.zeros(3), np.zeros(3)), [], 0.0)
    assert "milp" not in out.diagnostics
    np.testing.assert_allclose(out.reference, out.global_reference)


def test_resample_prediction_and_channel():
    msg = Message("A", 1.0, np.array([0.0, 0.0, 0.0]), np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),
                  np.zeros(3), 1.0)
    r = resample_prediction(msg, 1.5, 3, 0.5, extrapolate=True)
    np.testing.assert_allclose(r[:, 0], [0.5, 1.0, 1.5, 2.0])
    r = resample_prediction(msg, 2.5, 2, 1.0, extrapolate=True)
    np.testing.assert_allclose(r[:, 0], [1.5, 2.5, 3.5])
    r = resample_prediction(msg, 2.5, 2, 1.0, extrapolate=False)
    np.testing.assert_allclose(r[:, 0], [1.5, 2.0, 2.0])
    ch = IdealChannel()
    ch.send(msg, 1.0)
    ch.send(Message("A", 0.5, msg.pose, msg.predicted, msg.predicted_psi, 1.0), 1.0)  # older: ignored
    assert ch.receive("A", 2.0) == [] and ch.receive("B", 2.0)[0].stamp == 1.0


def _resample_prediction_numpy(msg, t, n, ts, extrapolate):
    """controllers.protocol.resample_prediction in numpy, as it was before it was compiled."""
    pred = np.asarray(msg.predicted, dtype=float).reshape(-1, 2)
    if len(pred) == 0:
        pred = np.asarray(msg.pose, dtype=float)[None, :2]
    tt = msg.stamp + msg.dt * np.arange(len(pred)) if len(pred) > 1 else np.array([msg.stamp])
    q = t + ts * np.arange(n + 1)
    out = np.column_stack([np.interp(q, tt, pred[:, 0]), np.interp(q, tt, pred[:, 1])])
    if extrapolate and len(pred) >= 2 and msg.dt > 0:
        vel = (pred[-1] - pred[-2]) / msg.dt
        late = q > tt[-1]
        out[late] = pred[-1] + (q[late] - tt[-1])[:, None] * vel
    return out


def test_resample_prediction_is_the_numpy_form_bit_for_bit():
    """``resample_prediction`` (compiled, controllers/protocol_kernels.py) gives the numpy
    form's values exactly: random predictions (none, one, two and more points), stamps,
    spacings, horizons (one point too) and query times before, inside (on the knots too), at
    the end and past it, extrapolated or held, NaN query."""
    rng = np.random.default_rng(5)
    for k in range(3000):
        m = int(rng.integers(0, 22))
        stamp, dt = float(rng.uniform(0, 500)), float(rng.choice([0.5, 0.1, 0.25, 0.3]))
        pred = rng.normal(0, 40, (m, 2))
        msg = Message("A", stamp, np.array([1.0, 2.0, 0.3]), pred, np.zeros(m), dt)
        t = stamp + float(rng.uniform(-1.0, (m + 2) * dt))
        if k % 5 == 0 and m:
            t = stamp + dt * int(rng.integers(0, m))          # on a knot
        if k == 7:
            t = float("nan")
        n, ts = int(rng.choice([0, 1, 10, 20])), float(rng.choice([0.5, 0.1, 0.3]))
        for extra in (True, False):
            got = resample_prediction(msg, t, n, ts, extra)
            want = _resample_prediction_numpy(msg, t, n, ts, extra)
            assert got.shape == want.shape == (n + 1, 2)
            np.testing.assert_array_equal(got, want)


def test_registry():
    assert {"flmpc", "nmpc", "pi"} <= set(controller_names())     # plus any installed plug-ins
    with pytest.raises(ValueError, match="allowed names"):
        make_controller("no_such_controller", PARAMS, {})
    with pytest.raises(ValueError, match="role"):
        make_agent("x", StubController(), PARAMS, role="boss")
    a = make_agent("F", StubController(), PARAMS, role="follower", leader_id="L",
                   follower_settings={"headway": 5, "offset": -2}, local_planner=False)
    assert a.local_planner is None and a.guidance.settings.offset == -2.0


@pytest.mark.parametrize("name", ["pi", "nmpc", "flmpc"])
def test_registry_builds_real_controllers(name):
    try:
        cls, scls = lookup(name)
    except ImportError as exc:  # another engineer's file missing: fail loudly, never skip
        raise AssertionError(f"controller {name} not importable: {exc!r}")
    c = make_controller(name, PARAMS, {})
    assert c.name == name and c.ts == pytest.approx(TS) and c.horizon >= 1


def test_closed_loop_runs_are_identical():
    """Same inputs, same results: the MILP budget is deterministic (work limits, not time)."""
    def once():
        route = Route(np.array([[0.0, 0.0], [200.0, 0.0]]), speed=0.5)
        obj = np.array([[6.0, 0.3], [6.0, -0.3]])
        leader = Agent("L", LeaderPlanner(route), StubController(3, with_prediction=True),
                       LocalPlanner(), static_points=obj)
        follower = Agent("F", FollowerPlanner("L", FollowerSettings(headway=5.0, offset=2.0)),
                         StubController(3), LocalPlanner(), static_points=obj)
        x = {"L": np.zeros(6), "F": np.array([-2.5, 2.0, 0, 0, 0, 0])}
        return _run([leader, follower], x, 30)
    a, b = once(), once()
    for vid in ("L", "F"):
        for (ta, xa, oa), (tb, xb, ob) in zip(a[vid], b[vid]):
            np.testing.assert_array_equal(xa, xb)
            np.testing.assert_array_equal(oa.reference, ob.reference)
            assert oa.diagnostics["milp"].status == ob.diagnostics["milp"].status


def test_plan_horizon_decoupled_from_controller():
    """Np = 10 local plan; the controller's 20-step reference is the plan continued by the
    global reference shifted by the plan's final offset; the message covers 20 steps."""
    route = Route(np.array([[0.0, 0.0], [200.0, 0.0]]), speed=0.5)
    a = Agent("L", LeaderPlanner(route), StubController(20), LocalPlanner(),
              static_points=np.array([[3.0, 0.2]]))
    assert a.plan_horizon == 10 and a.reference_horizon == 20
    out = a.step(Observation(0.0, np.zeros(3), np.zeros(3)), [], 0.0)
    ref, g = out.reference, out.global_reference
    assert ref.shape == (21, 3) and out.message.predicted.shape == (21, 2)
    off = ref[10, :2] - g[10, :2]
    np.testing.assert_allclose(ref[11:, :2], g[11:, :2] + off, atol=1e-12)


def _stopped_msg(vid, t, pos, n=11):
    """A message of vessel vid at stamp t: at pos, predicting to stay there."""
    pos = np.asarray(pos, float)
    return Message(vid, t, np.r_[pos, 0.0], np.tile(pos, (n, 1)), np.zeros(n), TS)


def test_neighbour_margin_is_the_measured_prediction_error():
    """The agent measures how far another vessel ended up from where its previous message said
    it would be, keeps the largest such error of the last window (capped), and the local
    planner keeps that much more distance from it; 'off' trusts the predictions (the paper)."""
    route = Route(np.array([[0.0, 0.0], [60.0, 0.0]]), speed=0.5)

    def agent(**ast):
        return make_agent("A", StubController(), PARAMS, route=route, agent_settings=ast)

    a = agent()
    obs = Observation(0.0, np.zeros(3), np.zeros(3))
    a.step(obs, [_stopped_msg("B", 0.0, [10.0, 3.0])], 0.0)
    assert a.neighbour_margins(0.0) == {"B": 0.0}                 # nothing to compare yet
    a.step(obs, [_stopped_msg("B", 0.5, [10.7, 3.0])], 0.5)       # said it stays: 0.7 m off
    assert a.neighbour_margins(0.5)["B"] == pytest.approx(0.7, abs=1e-12)
    a.step(obs, [_stopped_msg("B", 1.0, [10.7, 3.2])], 1.0)       # kept its word within 0.2 m
    assert a.neighbour_margins(1.0)["B"] == pytest.approx(0.7, abs=1e-12)   # the largest counts
    a.step(obs, [_stopped_msg("B", 1.5, [13.7, 3.2])], 1.5)       # 3 m off: capped at 1 m
    assert a.neighbour_margins(1.5)["B"] == pytest.approx(1.0, abs=1e-12)
    # errors older than the window (10 s) no longer count
    for k in range(4, 30):
        a.step(obs, [_stopped_msg("B", k * TS, [13.7, 3.2])], k * TS)
    assert a.neighbour_margins(29 * TS)["B"] == pytest.approx(0.0, abs=1e-12)
    # the planner is given the margin: a vessel with a 0.8 m error, stopped on the track
    b = agent(neighbour_margin_max=0.8)
    b.step(obs, [_stopped_msg("B", 0.0, [4.0, 0.0])], 0.0)
    out = b.step(obs, [_stopped_msg("B", 0.5, [3.0, 0.0])], 0.5)    # 1 m off, capped 0.8
    assert b.neighbour_margins(0.5)["B"] == pytest.approx(0.8, abs=1e-12)
    d = np.linalg.norm(out.reference[1:, :2] - np.array([3.0, 0.0]), axis=1)
    # B has no fleet, so no rule orders the pair: the plan-consistency bound c adds to the extra
    c_ = b.local_planner.settings.plan_consistency
    assert d.min() >= 1.5 + 0.4 + 0.8 + c_ - 1e-6                 # d_safe + margin + extra + c
    assert d.min() <= 1.5 + 0.4 + 0.8 + c_ + 0.3                  # and it does come up to it
    c = agent(neighbour_margin="none")
    c.step(obs, [_stopped_msg("B", 0.0, [10.0, 3.0])], 0.0)
    c.step(obs, [_stopped_msg("B", 0.5, [10.7, 3.0])], 0.5)
    assert c.neighbour_margins(0.5) == {"B": 0.0}
    with pytest.raises(ValueError, match="neighbour_margin"):
        AgentSettings(neighbour_margin="trust")


def test_a_leader_adds_no_neighbour_margin_for_its_own_followers():
    """A leader's own followers yield to it: its planner trusts their predictions; a vessel
    of another fleet (or one it knows nothing of) still gets the measured margin."""
    route = Route(np.array([[0.0, 0.0], [60.0, 0.0]]), speed=0.5)
    fleets = {"L": "L", "F": "L", "M": "M", "G": "M"}
    a = make_agent("L", StubController(), PARAMS, route=route, fleets=fleets)
    obs = Observation(0.0, np.zeros(3), np.zeros(3))
    for vid in ("F", "G", "X"):
        a.step(obs, [_stopped_msg(vid, 0.0, [10.0, 3.0])], 0.0)
    a.step(obs, [_stopped_msg(v, 0.5, [10.6, 3.0]) for v in ("F", "G", "X")], 0.5)
    m = a.neighbour_margins(0.5)
    assert m["F"] == 0.0
    assert m["G"] == pytest.approx(0.6, abs=1e-12) and m["X"] == pytest.approx(0.6, abs=1e-12)
    f = make_agent("F", StubController(), PARAMS, role="follower", leader_id="L", fleets=fleets)
    f.step(obs, [_stopped_msg("L", 0.0, [10.0, 3.0])], 0.0)
    f.step(obs, [_stopped_msg("L", 0.5, [10.6, 3.0])], 0.5)
    assert f.neighbour_margins(0.5)["L"] == pytest.approx(0.6, abs=1e-12)   # a follower does


def test_priority_error_limit_plans_round_a_vessel_that_cannot_keep_its_word():
    """A leader has right of way over its follower B (plan_consistency 0.5 m): it keeps only
    d_safe + margin from B's prediction. B is 1 m off its previous prediction; with
    priority_error_limit 1.0 m the leader plans round B as a vessel it yields to and keeps the
    bound's 0.5 m more without being held for B. Without the limit the leader is held for B
    (B is stopped on its track, so the held plan has no room): the bound is lifted and the
    lifted plan keeps the 0.5 m more too, but only by way of the lift."""
    route = Route(np.array([[0.0, 0.0], [60.0, 0.0]]), speed=0.5)
    obs = Observation(0.0, np.zeros(3), np.zeros(3))
    dist, status = {}, {}
    for lim in (None, 1.0):
        a = Agent("A", LeaderPlanner(route, fleets={"B": "A"}, vessel_id="A"), StubController(),
                  LocalPlanner(LocalPlannerSettings(plan_consistency=0.5, time_limit=60.0)),
                  settings=AgentSettings(priority_error_limit=lim))
        a.step(obs, [_stopped_msg("B", 0.0, [4.0, 0.0])], 0.0)
        out = a.step(obs, [_stopped_msg("B", 0.5, [3.0, 0.0])], 0.5)   # 1 m off its prediction
        assert a.prediction_errors(0.5)["B"] == pytest.approx(1.0, abs=1e-12)
        dist[lim] = float(np.linalg.norm(out.reference[1:, :2] - np.array([3.0, 0.0]), axis=1).min())
        status[lim] = out.diagnostics["milp"].status
    assert "consistency lifted" in status[None], status          # held for B, no room: lifted
    assert "consistency lifted" not in status[1.0], status       # not held for B at all
    assert 2.4 - 1e-6 <= dist[None] <= 2.4 + 0.3, dist          # the lift keeps the 0.5 m more
    assert 2.4 - 1e-6 <= dist[1.0] <= 2.4 + 0.3, dist           # + the bound's 0.5 m


def test_uncertainty_margin_from_a_shared_position_sigma():
    """A vessel that says its own position is uncertain (``Message.position_sigma``) is given
    k sqrt(s_own^2 + s_j^2) more room, s = sigma / sqrt(2) per axis; 0 or k = 0: no extra.
    Vessel A, at rest at the start of its route, plans towards B stopped on it 3.5 m ahead
    (its 5 s plan would reach 2 m from B)."""
    route = Route(np.array([[0.0, 0.0], [60.0, 0.0]]), speed=1.0)
    B = np.array([3.5, 0.0])
    obs = Observation(0.0, np.zeros(3), np.zeros(3))

    def min_dist(sigma, **ast):
        a = make_agent("A", StubController(), PARAMS, route=route,
                       agent_settings={"neighbour_margin": "none", **ast})
        m = _stopped_msg("B", 0.0, B)
        m = Message(m.vessel_id, m.stamp, m.pose, m.predicted, m.predicted_psi, m.dt, position_sigma=sigma)
        out = a.step(obs, [m], 0.0)
        return (float(np.linalg.norm(out.reference[1:, :2] - B, axis=1).min()),
                a.local_planner.settings.plan_consistency)

    base = 1.5 + 0.4                                                # d_safe_vessel + margin
    d0, c_ = min_dist(0.0)
    assert base + c_ - 1e-6 <= d0 <= base + c_ + 0.3
    d1, _ = min_dist(0.5)                                           # k = 2: 2 * 0.5 / sqrt(2)
    extra = 2.0 * 0.5 / np.sqrt(2.0)
    assert base + c_ + extra - 1e-6 <= d1 <= base + c_ + extra + 0.3
    d2, _ = min_dist(0.5, uncertainty_margin=0.0)
    assert d2 == pytest.approx(d0, abs=1e-9)
    with pytest.raises(ValueError, match="uncertainty_margin"):
        AgentSettings(uncertainty_margin=-1.0)


def test_uncertainty_margin_from_the_own_estimate_in_a_gnss_dropout():
    """With no GNSS reading the agent's EKF has only compass and gyro: its position sigma is
    the initial one (P0 = identity: sqrt(2) m) and grows; the planner keeps k s_own more from
    a static point on the track (4.2 m ahead; the 5 s plan would reach 1.5 m from it), and the
    outgoing message carries the sigma it planned with."""
    from controllers.protocol import Measurement, Measurements

    route = Route(np.array([[0.0, 0.0], [60.0, 0.0]]), speed=1.0)
    rock = np.array([[4.2, 0.0]])
    readings = (0.0, (Measurement("heading", 0.0, np.array([0.0])), Measurement("gyro", 0.0, np.array([0.0]))))
    for k_u in (2.0, 1.0, 0.0):
        a = make_agent("A", StubController(), PARAMS, route=route, static_points=rock,
                       agent_settings={"uncertainty_margin": k_u},
                       navigation={"settings": {}, "initial": ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))})
        out = a.step(Measurements(0.0, (readings,)), [], 0.0)
        sigma = out.estimate.position_sigma
        assert sigma == pytest.approx(np.sqrt(2.0), rel=1e-6)
        assert out.message.position_sigma == pytest.approx(sigma, rel=1e-12)
        d = np.linalg.norm(out.reference[1:, :2] - rock[0], axis=1).min()
        want = 1.5 + 0.4 + k_u * sigma / np.sqrt(2.0)               # d_safe_obstacle + margin + k s
        assert d >= want - 1e-6, (k_u, sigma, d, want)
        if k_u > 0:
            assert d <= want + 0.3, (k_u, sigma, d, want)           # the bound is what holds it
