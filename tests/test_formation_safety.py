"""Safety of the guidance on constructed cases (issue 18): every plan and every fallback of the
local planner keeps the separation its exit states (checked here independently of the
planner's own check), and the follower's safe spacing (eq. 14'-16') keeps slots apart.

Exits and what they state (controllers/guidance/local_planner.py, "Fallback guarantees"),
with D the safety distance of a pair, d_now its distance at the measured position and
base = max(d_now - 0.02, 0.05):

    MILP / warm_start : dist_i >= min(D + margin, base + i v_recover ts)
    relaxed / wide    : dist_i >= min(D + margin, base)
    brake             : dist_i >= min(D, base)
    evade             : the least intrusion into min(D, base) among braking and move-away plans
"""

import math

import numpy as np
import pytest

from controllers.guidance import (FollowerPlanner, FollowerSettings, LeaderPlanner, LocalPlanner,
                                  LocalPlannerSettings, Route, points_from_polyline)
from controllers.protocol import Message

TS = 0.5
TOL = 1e-4


def _pairs(p0, N, others, pts, st):
    """(required D, d_now, per-step points (N, P, 2), radius) of every pair (independent code)."""
    D, now, Q, rad = [], [], [], []
    if pts is not None and len(pts):
        P = np.asarray(pts, float)
        r = P[:, 2] if P.shape[1] == 3 else np.zeros(len(P))
        P = P[:, :2]
        for q, rr in zip(P, r):
            D.append(st.d_safe_obstacle + rr)
            now.append(np.linalg.norm(q - p0))
            Q.append(np.tile(q, (N, 1)))
            rad.append(rr)
    for o in others:
        o = np.asarray(o, float)
        idx = np.minimum(np.arange(1, N + 1), len(o) - 1)
        D.append(st.d_safe_vessel)
        now.append(np.linalg.norm(o[0] - p0))
        Q.append(o[idx])
        rad.append(0.0)
    return np.array(D), np.array(now), np.stack(Q, axis=1), np.array(rad)


def stated_bound(name, D, now, N, st):
    base = np.maximum(now - 0.02, 0.05)[None, :] * np.ones((N, 1))
    i = np.arange(1, N + 1)[:, None]
    if name in (None, "warm_start"):
        return np.minimum((D + st.margin)[None, :], base + i * st.v_recover * TS)
    if name in ("relaxed", "wide"):
        return np.minimum((D + st.margin)[None, :], base)
    return np.minimum(D[None, :], base)          # brake (and evade when it can)


def intrusion(pos, p0, others, pts, st):
    N = len(pos) - 1
    D, now, Q, _ = _pairs(p0, N, others, pts, st)
    dist = np.linalg.norm(pos[1:, None, :] - Q, axis=2)
    return float(np.max(stated_bound("brake", D, now, N, st) - dist))


def assert_exit_keeps_its_bound(lp, plan, p0, others, pts):
    """The plan keeps the separation its exit states, to every pair at every step."""
    st = lp.settings
    name = plan.diagnostics.fallback
    N = len(plan.positions) - 1
    if not len(others) and (pts is None or not len(pts)):
        return name
    D, now, Q, _ = _pairs(np.asarray(p0, float)[:2], N, others, pts, st)
    dist = np.linalg.norm(plan.positions[1:, None, :] - Q, axis=2)
    if name == "evade" and "NOT kept" in plan.diagnostics.status:
        return name
    assert np.all(dist >= stated_bound(name, D, now, N, st) - TOL), (name, plan.diagnostics.status)
    assert lp.last_check["kept"], lp.last_check
    return name


def test_stopped_vessel_ahead_on_the_track_open_water_and_channel():
    """A vessel stopped on the track: in open water the plan goes round it; in a channel too
    narrow to pass, the plan stops behind it. Every plan keeps its stated bound."""
    route = Route(np.array([[0.0, 0.0], [40.0, 0.0]]), speed=1.0)
    stopped = np.array([12.0, 0.2])
    walls = np.vstack([points_from_polyline([[-5, 2.0], [45, 2.0]], 0.5),
                       points_from_polyline([[-5, -2.0], [45, -2.0]], 0.5)])
    for pts, passes in ((None, True), (walls, False)):
        lp = LocalPlanner(LocalPlannerSettings())
        lead = LeaderPlanner(route)
        eta = np.zeros(3)
        dmin = np.inf
        for k in range(60):
            ref = lead.reference(k * TS, eta, 10, TS)
            others = [np.tile(stopped, (11, 1))]
            plan = lp.plan(eta, ref, TS, others, pts, v0=np.zeros(2))
            assert_exit_keeps_its_bound(lp, plan, eta, others, pts)
            eta = plan.eta_d[1].copy()
            dmin = min(dmin, float(np.linalg.norm(eta[:2] - stopped)))
        assert dmin >= 1.5 + 0.4 - TOL                    # d_safe + margin, never less
        if passes:
            assert eta[0] > 20.0                          # went round
        else:
            assert eta[0] < stopped[0] - 1.9 + TOL        # waits behind it


def test_head_on_crossing_two_planners():
    """Two vessels head-on on the same line, each planning against the other's shared plan
    (one step old, as the agents exchange them): they pass at d_safe or more."""
    st = LocalPlannerSettings()
    A, B = LocalPlanner(st), LocalPlanner(st)
    ra = LeaderPlanner(Route(np.array([[0.0, 0.0], [40.0, 0.0]]), speed=1.0))
    rb = LeaderPlanner(Route(np.array([[30.0, 0.3], [-10.0, 0.3]]), speed=1.0))
    ea, eb = np.zeros(3), np.array([30.0, 0.3, math.pi])
    pa = pb = None
    dmin = np.inf
    for k in range(60):
        t = k * TS
        oa = [] if pb is None else [np.vstack([pb[1:], pb[-1:]])]   # B's plan, shifted to now
        ob = [] if pa is None else [np.vstack([pa[1:], pa[-1:]])]
        plan_a = A.plan(ea, ra.reference(t, ea, 10, TS), TS, oa, None)
        plan_b = B.plan(eb, rb.reference(t, eb, 10, TS), TS, ob, None)
        assert_exit_keeps_its_bound(A, plan_a, ea, oa, None)
        assert_exit_keeps_its_bound(B, plan_b, eb, ob, None)
        pa, pb = plan_a.positions, plan_b.positions
        ea, eb = plan_a.eta_d[1].copy(), plan_b.eta_d[1].copy()
        dmin = min(dmin, float(np.linalg.norm(ea[:2] - eb[:2])))
    assert dmin >= 1.5
    assert ea[0] > 25.0 and eb[0] < 5.0                   # both got past


def test_squeeze_through_the_bridge_opening():
    """Three vessels abreast at -2.5, 0, +2.5 m go through the 8 m opening of canal_bridge
    (piers at |y| >= 4): they close up to pass, keep d_safe from the piers and each other."""
    from testbed import resources
    from testbed.plant.canal_map import load_map

    pts = load_map(resources.map_path("canal_bridge")).point_masses(1.0)
    pts = pts[np.abs(pts[:, 0] - 100.0) < 25.0]
    st = LocalPlannerSettings()
    lanes = (-2.5, 0.0, 2.5)
    lead = [LeaderPlanner(Route(np.array([[88.0, y], [125.0, y]]), speed=0.5)) for y in lanes]
    lp = [LocalPlanner(st) for _ in lanes]
    eta = [np.array([88.0, y, 0.0]) for y in lanes]
    prev = [None] * 3
    d_v, d_w = np.inf, np.inf
    for k in range(80):
        plans = []
        for j in range(3):
            others = [np.vstack([prev[m][1:], prev[m][-1:]]) if prev[m] is not None else np.tile(eta[m][:2], (11, 1))
                      for m in range(3) if m != j]
            plan = lp[j].plan(eta[j], lead[j].reference(k * TS, eta[j], 10, TS), TS, others, pts)
            assert_exit_keeps_its_bound(lp[j], plan, eta[j], others, pts)
            plans.append(plan)
        prev = [p.positions for p in plans]
        eta = [p.eta_d[1].copy() for p in plans]
        for j in range(3):
            d_w = min(d_w, float(np.min(np.linalg.norm(pts[:, :2] - eta[j][:2], axis=1) - pts[:, 2])))
            for m in range(j + 1, 3):
                d_v = min(d_v, float(np.linalg.norm(eta[j][:2] - eta[m][:2])))
    assert d_v >= 1.5 and d_w >= 1.5 - TOL
    assert min(e[0] for e in eta) > 104.0                 # all through


def test_slot_on_top_of_another_vessel():
    """The safe spacing slides a slot that lies on another vessel back along the track to
    slot_clearance; the local planner keeps d_safe + margin from that vessel even when the
    global reference points at it."""
    st = FollowerSettings(headway=5.0, offset=0.0, min_speed=0.5, slot_clearance=2.5)
    fp = FollowerPlanner("L", st, fleets={"L": "L", "F": "L"}, vessel_id="F")
    # leader sailed north at 0.5 m/s and stopped at x = 20
    for k in range(91):
        t = k * TS
        x = min(0.25 * k, 20.0)
        fp.update([Message("L", t, np.array([x, 0.0, 0.0]), np.array([[x, 0.0]] * 11), np.zeros(11), TS)])
    t = 90 * TS
    ref0 = fp.reference(t, np.array([10.0, 0.0, 0.0]), 10, TS)
    slot = ref0[0, :2]
    np.testing.assert_allclose(slot, [20.0 - 2.5, 0.0], atol=1e-9)   # distance headway 5 s x 0.5 m/s
    # a vessel with no fleet information moored exactly on the slot
    X = np.array([17.5, 0.0])
    fp.update([Message("X", t, np.r_[X, 0.0], np.tile(X, (11, 1)), np.zeros(11), TS)])
    ref = fp.reference(t + TS, np.array([10.0, 0.0, 0.0]), 10, TS)
    assert fp.status == "slot_slid"
    d = np.linalg.norm(ref[:, :2] - X, axis=1)
    assert np.all(d >= 2.5 - 1e-9) and np.all(ref[:, 0] < X[0])     # slid back, behind it
    assert np.all(d <= 2.5 + st.slide_step + 1e-9)                    # ... no farther than needed
    # the local planner with a reference on top of the vessel keeps D + margin from it
    lp = LocalPlanner()
    ref_on = np.column_stack([np.linspace(14.0, 17.5, 11), np.zeros(11), np.zeros(11)])
    others = [np.tile(X, (11, 1))]
    plan = lp.plan(np.array([14.0, 0.0]), ref_on, TS, others, None)
    assert assert_exit_keeps_its_bound(lp, plan, np.array([14.0, 0.0]), others, None) is None
    assert np.min(np.linalg.norm(plan.positions[1:] - X, axis=1)) >= 1.9 - TOL


def _ring(r, n=12, centre=(0.0, 0.0)):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)])


def test_every_fallback_keeps_what_it_states():
    """Each exit of the safe chain, forced on a constructed case, keeps its stated bound;
    the diagnostics name the exit and why the ones before it failed."""
    ref = np.column_stack([np.zeros(11), 0.25 * np.arange(11), np.zeros(11)])
    # relaxed: two points 1.2 m either side; the MILP's growth to d_safe + margin is
    # unreachable under the polygon, "never closer than now" is not
    lp = LocalPlanner()
    pts = np.array([[1.2, 0.0], [-1.2, 0.0]])
    plan = lp.plan(np.zeros(2), ref, TS, [], pts, v0=np.zeros(2))
    assert assert_exit_keeps_its_bound(lp, plan, np.zeros(2), [], pts) == "relaxed"
    assert "relaxed (MILP infeasible" in plan.diagnostics.status
    # brake: boxed in by a ring at 1.0 m (infeasible for the MILP's square polygon); the
    # vessel moves at 0.4 m/s: it brakes to rest inside the horizon
    lp = LocalPlanner()
    ring = _ring(1.0)
    plan = lp.plan(np.zeros(2), ref, TS, [], ring, v0=np.array([0.0, 0.1]))
    assert assert_exit_keeps_its_bound(lp, plan, np.zeros(2), [], ring) == "brake"
    assert plan.diagnostics.failed and "MILP infeasible" in plan.diagnostics.status
    steps = np.linalg.norm(np.diff(plan.positions, axis=0), axis=1)
    assert steps[-1] < 1e-9                                # at rest by the end of the horizon
    # wide: the corridor forces progress into a point; after escalate_after braking exits the
    # wide corridor lets the vessel stop instead
    st = LocalPlannerSettings(max_deviation=0.3, recover_deviation=0.3, wide_deviation=20.0, escalate_after=2)
    lp = LocalPlanner(st)
    far = np.column_stack([np.zeros(11), np.full(11, 10.0), np.zeros(11)])
    q = np.array([[0.0, 2.0]])
    names = []
    for _ in range(3):
        plan = lp.plan(np.zeros(2), far, TS, [], q, v0=np.zeros(2))
        names.append(assert_exit_keeps_its_bound(lp, plan, np.zeros(2), [], q))
    assert names == ["brake", "brake", "wide"]
    # evade: a slow vessel (v_max 0.3 m/s) in a channel with another vessel's prediction
    # running into it at 1 m/s: no plan keeps d_safe; evade is the least bad and never worse
    # than braking or standing still
    st = LocalPlannerSettings(v_max=0.3, evade_speed=0.3)
    walls = np.vstack([points_from_polyline([[2.0, -10], [2.0, 10]], 0.5),
                       points_from_polyline([[-2.0, -10], [-2.0, 10]], 0.5)])
    lp = LocalPlanner(st)
    onc = [np.column_stack([np.zeros(11), 4.0 - 0.5 * np.arange(11)])]
    plan = lp.plan(np.zeros(2), ref, TS, onc, walls, v0=np.zeros(2))
    assert plan.diagnostics.fallback in ("evade", "brake") and "NOT kept" in plan.diagnostics.status
    hold = np.zeros((11, 2))
    assert intrusion(plan.positions, np.zeros(2), onc, [], st) <= intrusion(hold, np.zeros(2), onc, [], st) + 1e-9
    assert plan.positions[-1, 1] < -0.5                    # it backs away from the oncoming vessel
    d_w = np.min(np.linalg.norm(plan.positions[1:, None, :] - walls[None], axis=2))
    assert d_w >= 1.5 - TOL                                # never into the walls while evading


def test_legacy_chain_still_selectable():
    """fallback="previous_slow" is the chain as before issue 18 (vessels_only ignores walls)."""
    ring = _ring(1.0)
    ref = np.column_stack([0.5 * np.arange(11), np.zeros(11), np.zeros(11)])
    lp = LocalPlanner(LocalPlannerSettings(fallback="hold", escalate_after=2, v_recover=0.0,
                                           recover_deviation=0.5))
    names = [lp.plan(np.zeros(2), ref, TS, [], ring).diagnostics.fallback for _ in range(3)]
    assert names[:2] == ["hold", "hold"] and names[2] in ("vessels_only", "global_clipped")


# --- the follower's safe spacing (eq. 14'-16') -------------------------------------------------

def _lead_msgs(fp, xs, t0=0.0, v_pred=0.0):
    """Leader messages at the poses xs (north), each predicting 10 steps at v_pred m/s."""
    for k, x in enumerate(xs):
        t = t0 + k * TS
        pred = np.column_stack([x + v_pred * TS * np.arange(11), np.zeros(11)])
        fp.update([Message("L", t, np.array([x, 0.0, 0.0]), pred, np.zeros(11), TS)])
    return t0 + (len(xs) - 1) * TS


def test_safe_spacing_equals_eq16_at_speed():
    """With the leader faster than min_speed the safe spacing is eq. (16) exactly."""
    xs = 1.0 * TS * np.arange(40)                         # 1 m/s north
    refs = []
    for spacing in ("time", "safe"):
        fp = FollowerPlanner("L", FollowerSettings(headway=5.0, offset=2.0, spacing=spacing, min_speed=0.5))
        t = _lead_msgs(fp, xs, v_pred=1.0)
        refs.append(fp.reference(t, np.array([xs[-1] - 5.0, 2.0, 0.0]), 10, TS))
    np.testing.assert_array_equal(refs[0], refs[1])


def test_safe_spacing_holds_distance_when_the_leader_stops_or_reverses():
    """Paper form: the slot runs onto the stopped leader. Safe: it stays headway x min_speed
    behind along the track; when the leader backs up the slot backs up with it."""
    go = 0.5 * TS * np.arange(40)                          # 0.5 m/s for 20 s
    stop = np.full(30, go[-1])
    back = go[-1] - 0.25 * TS * np.arange(1, 31)           # then backs up at 0.25 m/s
    for spacing in ("time", "safe"):
        fp = FollowerPlanner("L", FollowerSettings(headway=5.0, offset=0.0, spacing=spacing, min_speed=0.5,
                                                   history_length=200.0))
        t = _lead_msgs(fp, np.concatenate([go, stop]))
        slot = fp.reference(t, np.array([go[-1] - 2.5, 0.0, 0.0]), 0, TS)[0]
        gap_stop = go[-1] - slot[0]
        if spacing == "time":
            assert gap_stop == pytest.approx(0.0, abs=1e-9)       # on top of the leader
            continue
        assert gap_stop == pytest.approx(2.5, abs=1e-9)           # 5 s x 0.5 m/s behind
        assert fp.status == "distance_headway"
        for k, x in enumerate(back):
            tk = t + (k + 1) * TS
            fp.update([Message("L", tk, np.array([x, 0.0, 0.0]), np.array([[x, 0.0]]), np.zeros(1), TS)])
            s = fp.reference(tk, np.array([x - 2.5, 0.0, 0.0]), 0, TS)[0]
            assert x - s[0] == pytest.approx(2.5, abs=1e-6)        # still 2.5 m behind


def test_yield_rules_are_acyclic():
    """Two followers in line (same offset, headways 5 and 10 s) behind a stopped leader: the
    rear one slides back behind the front one; the front one never yields to it."""
    fleets = {"L": "L", "A": "L", "B": "L"}
    mk = lambda vid, h: FollowerPlanner("L", FollowerSettings(headway=h, offset=0.0, min_speed=0.5,
                                                              slot_clearance=2.5), fleets=fleets, vessel_id=vid)
    A, B = mk("A", 5.0), mk("B", 10.0)
    xs = np.concatenate([0.5 * TS * np.arange(40), np.full(20, 19.5)])
    tA = _lead_msgs(A, xs)
    _lead_msgs(B, xs)
    # A lags 2 m behind its slot (17.0) and sits on B's slot (14.5); B is behind A
    posA, posB = np.array([15.0, 0.0]), np.array([12.0, 0.0])
    msgA = Message("A", tA, np.r_[posA, 0.0], np.tile(posA, (11, 1)), np.zeros(11), TS)
    msgB = Message("B", tA, np.r_[posB, 0.0], np.tile(posB, (11, 1)), np.zeros(11), TS)
    A.update([msgB])
    B.update([msgA])
    ra = A.reference(tA + TS, np.r_[posA, 0.0], 10, TS)
    rb = B.reference(tA + TS, np.r_[posB, 0.0], 10, TS)
    np.testing.assert_allclose(ra[:, 0], 19.5 - 2.5, atol=1e-9)   # A: its distance headway, unmoved
    assert A.status == "distance_headway" and B.status == "slot_slid"
    assert np.all(np.linalg.norm(rb[:, :2] - posA, axis=1) >= 2.5 - 1e-9) and np.all(rb[:, 0] < posA[0])
    assert B.yields_to("A", 1.0, 0.0) and not A.yields_to("B", 0.0, 1.0)
    # another fleet: priority by leader name; unknown vessels are yielded to
    C = FollowerPlanner("M", FollowerSettings(), fleets={"L": "L", "M": "M", "C": "M"}, vessel_id="C")
    assert C.yields_to("L", 0.0, 5.0) and C.yields_to("someone", 0.0, 5.0)
    D = FollowerPlanner("L", FollowerSettings(), fleets={"L": "L", "M": "M", "D": "L", "C": "M"}, vessel_id="D")
    assert not D.yields_to("C", 5.0, 0.0)


def test_leader_gives_way_to_a_fleet_with_priority():
    """Two leaders on crossing routes: 'bravo' (lower fleet priority) waits before the crossing
    while 'alpha' passes, then sails on at its speed; 'alpha' never waits for 'bravo'."""
    from controllers.guidance import LeaderSettings

    fleets = {"alpha": "alpha", "bravo": "bravo"}
    A = LeaderPlanner(Route(np.array([[0.0, -20.0], [0.0, 40.0]]), speed=1.0), LeaderSettings(), fleets, "alpha")
    B = LeaderPlanner(Route(np.array([[20.0, 0.0], [-40.0, 0.0]]), speed=1.0), LeaderSettings(), fleets, "bravo")
    assert B.gives_way_to("alpha") and not A.gives_way_to("bravo") and not B.gives_way_to("bravo")
    ea, eb = np.array([0.0, -20.0, math.pi / 2]), np.array([20.0, 0.0, math.pi])
    dmin, waited = np.inf, 0
    for k in range(80):
        t = k * TS
        ra, rb = A.reference(t, ea, 10, TS), B.reference(t, eb, 10, TS)
        waited += B.status == "giving_way"
        assert A.status != "giving_way"
        ma = Message("alpha", t, ea.copy(), ra[:, :2].copy(), ra[:, 2].copy(), TS)
        mb = Message("bravo", t, eb.copy(), rb[:, :2].copy(), rb[:, 2].copy(), TS)
        A.update([mb])
        B.update([ma])
        ea, eb = ra[1].copy(), rb[1].copy()          # perfect tracking
        dmin = min(dmin, float(np.linalg.norm(ea[:2] - eb[:2])))
    assert waited > 0 and dmin >= LeaderSettings().give_way - 0.5 - 1e-9
    assert eb[0] < -5.0                               # bravo got through after alpha
    # without a fleet map (the paper's single leader) nothing changes
    C = LeaderPlanner(Route(np.array([[20.0, 0.0], [-40.0, 0.0]]), speed=1.0))
    C.update([Message("alpha", 0.0, np.zeros(3), np.zeros((11, 2)), np.zeros(11), TS)])
    np.testing.assert_array_equal(C.reference(0.0, None, 10, TS),
                                  LeaderPlanner(Route(np.array([[20.0, 0.0], [-40.0, 0.0]]), speed=1.0)).reference(0.0, None, 10, TS))


def test_yield_order_is_consistent_between_two_followers_swapping_sides():
    """Two followers of one fleet, abreast, swap offsets in a turn of the leader's track while
    their positions jitter (by up to 0.4 m). Each decides whom it yields to from the poses both shared at the
    same stamp, so at every step exactly one of them yields; within the band the order, once
    decided, is held (no flip with every jostle); a clear lead decides it."""
    rng = np.random.default_rng(7)
    fleets = {"L": "L", "A": "L", "B": "L"}
    mk = lambda vid, y: FollowerPlanner("L", FollowerSettings(headway=6.0, offset=y, min_speed=0.5),
                                        fleets=fleets, vessel_id=vid)
    A, B = mk("A", 2.0), mk("B", -2.0)
    # the leader sails a quarter circle of radius 15 m at 0.5 m/s
    om = 0.5 / 15.0
    lead = lambda t: np.array([15.0 * math.sin(om * t), 15.0 * (1 - math.cos(om * t)), om * t])
    pa = pb = None
    held = []
    for k in range(120):
        t = k * TS
        L = lead(t)
        pred = np.array([lead(t + i * TS)[:2] for i in range(11)])
        msgs = [Message("L", t, L, pred, np.array([lead(t + i * TS)[2] for i in range(11)]), TS)]
        if pa is not None:               # each other's messages of the previous step
            msgs_a = msgs + [Message("B", t - TS, np.r_[pb, 0.0], np.tile(pb, (11, 1)), np.zeros(11), TS)]
            msgs_b = msgs + [Message("A", t - TS, np.r_[pa, 0.0], np.tile(pa, (11, 1)), np.zeros(11), TS)]
        else:
            msgs_a = msgs_b = msgs
        A.update(msgs_a)
        B.update(msgs_b)
        if k == 40:
            A.set_formation(offset=-2.0)
            B.set_formation(offset=2.0)
        # both followers behind the leader, abreast, jittering by up to 0.4 m along the track
        back = lead(max(t - 6.0, 0.0))
        c, s = math.cos(back[2]), math.sin(back[2])
        ja, jb = rng.uniform(-0.4, 0.4, 2)
        ea = np.array([back[0] + ja * c - s * A.offset, back[1] + ja * s + c * A.offset, back[2]])
        eb = np.array([back[0] + jb * c - s * B.offset, back[1] + jb * s + c * B.offset, back[2]])
        A.reference(t, ea, 10, TS)
        B.reference(t, eb, 10, TS)
        if pa is not None:
            assert A._order["B"] != B._order["A"], (t, A._order, B._order)   # exactly one yields
            held.append(B._order["A"])
        pa, pb = ea[:2].copy(), eb[:2].copy()
    # jitter of +-0.4 m stays within the 1 m band: the first order is held throughout
    assert len(set(held)) == 1
    # a clear lead (more than the band) decides, whatever was held
    first_yields = held[0]
    X = A if first_yields is False else B      # the one that did not yield ...
    s = 10.0
    assert X.yields_to("B" if X is A else "A", s + 1.5, s) is True      # ... yields to a vessel clearly ahead


def test_plan_consistency_keeps_a_plan_near_the_one_it_shared():
    """With plan_consistency, while another vessel is near, each planned row stays within the
    bound (plus the vessel's deviation from its previous plan) of the previous plan's row for
    the same time, though the reference jumps sideways; without it the plan follows the jump."""
    other = [np.tile(np.array([6.0, 6.0]), (11, 1))]            # a vessel near, off the track
    for cons in (0.0, 0.5):
        lp = LocalPlanner(LocalPlannerSettings(plan_consistency=cons))
        eta = np.zeros(3)
        ref0 = np.column_stack([0.5 * TS * np.arange(11), np.zeros(11), np.zeros(11)])
        first = lp.plan(eta, ref0, TS, other, None)
        ref1 = ref0.copy()
        ref1[:, 0] += 0.5 * TS
        ref1[:, 1] = 2.0                                           # the reference jumps 2 m sideways
        eta1 = np.r_[first.positions[1], 0.0]
        second = lp.plan(eta1, ref1, TS, other, None)
        dev = np.linalg.norm(second.positions[1:10] - first.positions[2:11], axis=1)
        if cons:
            assert np.all(dev <= 0.5 + 1e-9), dev                   # the plan moves at most 0.5 m
        else:
            assert dev.max() > 1.5                                  # it follows the jump
    # a vessel that yields to the one near (priority -1) is not held: it plans around it
    lp = LocalPlanner(LocalPlannerSettings(plan_consistency=0.5))
    first = lp.plan(eta, ref0, TS, other, None, other_priority=[-1])
    second = lp.plan(np.r_[first.positions[1], 0.0], ref1, TS, other, None, other_priority=[-1])
    assert np.linalg.norm(second.positions[1:10] - first.positions[2:11], axis=1).max() > 1.5


def _crossing(consistency, steps=16):
    """Two planners on crossing tracks (east along y = 0 at 1 m/s; north along x = 6 from y =
    -5 at 1 m/s), planning at the same instants, each against the other's previous plan (shifted
    one step, its last row extrapolated: what the agents share), tracking perfectly. A has right
    of way (priority +1), B yields (-1). Returns the smallest distance between the two plans made
    at the same instant (rows 1..N-1) and the statuses."""
    N = 10
    st = LocalPlannerSettings(plan_consistency=consistency)
    A, B = LocalPlanner(st), LocalPlanner(st)
    pA, pB = np.array([0.0, 0.0]), np.array([6.0, -5.0])
    vA, vB = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    t = TS * np.arange(N + 1)

    def ref(p, v):
        return np.column_stack([p + np.outer(t, v), np.full(N + 1, math.atan2(v[1], v[0]))])

    def shift(m):
        return np.vstack([m[1:], m[-1] + (m[-1] - m[-2])])

    msgA, msgB = ref(pA, vA)[:, :2], ref(pB, vB)[:, :2]
    worst, statuses = math.inf, []
    for k in range(steps):
        a = A.plan(pA, ref(np.array([0.0, 0.0]) + vA * TS * k, vA), TS, [shift(msgB)], None, other_priority=[1])
        b = B.plan(pB, ref(np.array([6.0, -5.0]) + vB * TS * k, vB), TS, [shift(msgA)], None, other_priority=[-1])
        worst = min(worst, float(np.linalg.norm(a.positions[1:N] - b.positions[1:N], axis=1).min()))
        statuses += [a.diagnostics.status, b.diagnostics.status]
        msgA, msgB = a.positions, b.positions
        pA, pB = a.positions[1], b.positions[1]
    return worst, statuses


def test_plan_consistency_with_priority_keeps_simultaneous_plans_apart():
    """Two planners re-planning at the same instant against each other's shared plans: without
    consistency both move into the space the other's old plan left (their new plans come within
    1 m of each other, though each kept d_safe + margin from the other's old plan); with
    plan_consistency c = 0.5 m, the vessel with right of way stays within c of its shared plan and
    the one that yields keeps c more, so the new plans keep d_safe + margin (1.9 m) apart."""
    st = LocalPlannerSettings()
    worst0, _ = _crossing(0.0)
    assert worst0 < 1.0, worst0
    worst, statuses = _crossing(0.5)
    assert worst >= st.d_safe_vessel + st.margin - 1e-6, (worst, statuses)
    assert not any(s.startswith(("brake", "evade")) for s in statuses), statuses


def test_bearing_frame_holds_a_vessel_at_d_safe_on_a_diagonal():
    """A vessel on the diagonal of another (stationary, at the origin), 2.05 m from it, with its
    reference 1.8 m from it (inside d_safe + margin = 1.9 m). In the bearing frame the square's
    face is across the bearing: the plan stops at 1.9 m, 0.07 m (per axis) short of the
    reference. In the axes frame the vessel sits at a corner of the square, whose faces are
    1.9 m out per axis: the plan must keep |dx| or |dy| >= 1.9 m, at least 0.63 m (per axis)
    from the reference. Both keep the Euclidean 1.9 m at every row (inf-norm objective, so the
    bearing frame's optimum is unique)."""
    other = [np.zeros((11, 2))]
    ref = np.column_stack([np.full((11, 2), 1.8 / math.sqrt(2.0)), np.full(11, math.pi / 4)])
    p0 = np.array([1.45, 1.45, math.pi / 4])
    dev = {}
    for frame in ("axes", "bearing"):
        lp = LocalPlanner(LocalPlannerSettings(separation_frame=frame, objective_norm="inf",
                                               plan_consistency=0.0))
        plan = lp.plan(p0, ref, TS, other, None)
        assert plan.diagnostics.status == "optimal", (frame, plan.diagnostics.status)
        d = np.linalg.norm(plan.positions[1:], axis=1)
        assert d.min() >= 1.9 - 1e-6, (frame, d.min())
        dev[frame] = float(np.max(np.abs(plan.positions[-1] - ref[-1, :2])))
    assert dev["bearing"] <= (1.9 - 1.8) / math.sqrt(2.0) + 1e-6, dev
    assert dev["axes"] >= 1.9 - 1.8 / math.sqrt(2.0) - 1e-6, dev


def _lifted_case(b_pos):
    """A vessel with right of way over B (at b_pos, held; plan_consistency 0.5) plans along x,
    then finds C, which it yields to, parked on its track at (3, 0): (settings, second plan,
    B's and C's predictions)."""
    st = LocalPlannerSettings(plan_consistency=0.5)
    lp = LocalPlanner(st)
    t = TS * np.arange(11)
    ref0 = np.column_stack([1.0 * t, np.zeros(11), np.zeros(11)])
    B = np.tile(np.asarray(b_pos, dtype=float), (11, 1))
    first = lp.plan(np.zeros(3), ref0, TS, [B], None, other_priority=[1])
    C = np.tile(np.array([3.0, 0.0]), (11, 1))
    ref1 = np.column_stack([0.5 + 1.0 * t, np.zeros(11), np.zeros(11)])
    second = lp.plan(np.r_[first.positions[1], 0.0], ref1, TS, [B, C], None, other_priority=[1, -1])
    return st, second, B, C


def test_plan_consistency_is_lifted_when_it_leaves_no_plan():
    """A vessel with right of way over B (near, so its plan is held within c of the previous
    one) finds a vessel C it yields to parked on its previous plan's track: no plan keeps the
    bound and C's distance, so the bound is lifted and the MILP solved again (status says so);
    the plan keeps d_safe + margin + c from C and is not a recovery exit."""
    st, second, B, C = _lifted_case([0.0, 3.0])
    assert "consistency lifted" in second.diagnostics.status, second.diagnostics.status
    assert second.diagnostics.fallback is None
    dC = np.linalg.norm(second.positions[1:] - C[1:], axis=1)
    assert dC.min() >= st.d_safe_vessel + st.margin + st.plan_consistency - 1e-6, dC.min()


def test_lifted_plan_keeps_c_more_from_the_vessels_that_yield():
    """Once the bound is lifted the plan is no longer held within c of what it shared, so it
    keeps d_safe + margin + c from the vessel that yields to it as well (that vessel planned
    round the shared plan with only c to spare). B, which yields, waits 4.5 m to the side of the
    way round C: the lifted plan keeps >= 2.4 m from it (the lift without the extra kept
    1.9 m: 2.12 m here)."""
    st, second, B, C = _lifted_case([3.0, -4.5])
    assert "consistency lifted" in second.diagnostics.status, second.diagnostics.status
    assert second.diagnostics.fallback is None
    bound = st.d_safe_vessel + st.margin + st.plan_consistency
    for other in (B, C):
        d = np.linalg.norm(second.positions[1:] - other[1:], axis=1)
        assert d.min() >= bound - 1e-6, d.min()
