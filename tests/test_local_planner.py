"""MILP local planner, eq. (8)-(12): separation, speed bounds, fallback, settings."""

import math

import numpy as np
import pytest

from controllers.guidance import (LeaderPlanner, LocalPlanner, LocalPlannerSettings, Route,
                                  point_masses, points_from_polygon, points_from_polyline)

TS = 0.5
TOL = 1e-4  # m: tolerance on the Euclidean distance (HiGHS feasibility tolerance, big-M)


def _sail(planner, route, steps, N, others_fn=lambda t, N: [], pts=None, eta0=(0.0, 0.0, 0.0)):
    """Perfect tracking of the plan: the vessel moves to plan row 1 each step."""
    lead = LeaderPlanner(route)
    eta = np.array(eta0, float)
    track, plans = [eta[:2].copy()], []
    for k in range(steps):
        t = k * TS
        ref = lead.reference(t, eta, N, TS)
        plan = planner.plan(eta, ref, TS, others_fn(t, N), pts)
        plans.append(plan)
        eta = plan.eta_d[1].copy()
        track.append(eta[:2].copy())
    return np.array(track), plans


def test_keeps_d_safe_from_static_object_on_route():
    st = LocalPlannerSettings(d_safe_obstacle=1.5, v_max=1.5, time_limit=60.0)  # generous: no speed dependence
    route = Route(np.array([[0.0, 0.0], [60.0, 0.0]]), speed=1.0)
    # on the route, 0.3 m off-centre (an exactly symmetric object makes both sides tie, and
    # proving optimality then takes HiGHS seconds)
    obj = points_from_polygon(np.array([[20.0, -0.7], [22.0, -0.7], [22.0, 1.3], [20.0, 1.3]]), 1.0)
    track, plans = _sail(LocalPlanner(st), route, 90, 10, pts=obj)
    for plan in plans:   # every planned point, not only the sailed ones
        d = np.linalg.norm(plan.positions[1:, None, :] - obj[None, :, :], axis=2)
        assert d.min() >= 1.5 - TOL
        assert not plan.diagnostics.failed
        steps = np.linalg.norm(np.diff(plan.positions, axis=0), axis=1)
        assert steps.max() <= 1.5 * TS + 1e-6           # v_max kept (true norm)
    assert track[-1, 0] > 40.0                           # it got past the object
    assert np.abs(track[:, 1]).max() > 2.0               # ... by going around it
    assert np.abs(track[-1, 1]) < 0.05                   # and back on the route


def test_keeps_d_safe_from_crossing_vessel():
    st = LocalPlannerSettings(d_safe_vessel=2.0, time_limit=60.0)
    route = Route(np.array([[0.0, 0.0], [60.0, 0.0]]), speed=1.0)

    def crossing(t, N):  # crosses the route at x = 15 at t = 15 s, from east to west
        tt = t + TS * np.arange(N + 1)
        return [np.column_stack([np.full(N + 1, 15.0), 15.0 - 1.0 * tt])]

    track, plans = _sail(LocalPlanner(st), route, 60, 10, others_fn=crossing)
    for k, p in enumerate(track[1:]):
        other = crossing((k + 1) * TS, 0)[0][0]
        assert np.linalg.norm(p - other) >= 2.0 - TOL
    # the planned positions keep the distance to the time-indexed predictions too
    for k, plan in enumerate(plans):
        o = crossing(k * TS, 10)[0]
        assert np.linalg.norm(plan.positions[1:] - o[1:], axis=1).min() >= 2.0 - TOL
    assert track[-1, 0] > 25.0


def test_boxed_in_returns_documented_fallback():
    ring = np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 12, endpoint=False)),
                            np.sin(np.linspace(0, 2 * np.pi, 12, endpoint=False))])
    ref = np.column_stack([0.5 * np.arange(11), np.zeros(11), np.zeros(11)])
    for fb, expect in (("hold", "hold"), ("previous_slow", "hold"), ("global_clipped", "global_clipped")):
        lp = LocalPlanner(LocalPlannerSettings(fallback=fb))
        plan = lp.plan(np.zeros(2), ref, TS, [], ring)
        assert plan.diagnostics.failed and plan.diagnostics.fallback == expect
        assert plan.positions.shape == (11, 2) and plan.eta_d.shape == (11, 3)
        if expect == "hold":
            np.testing.assert_allclose(plan.positions, 0.0)
            np.testing.assert_allclose(plan.eta_d[:, 2], 0.0)   # heading held
    # previous_slow with a previous plan: the previous steps at half speed
    lp = LocalPlanner(LocalPlannerSettings(fallback="previous_slow", fallback_speed_factor=0.5))
    lp.plan(np.zeros(2), ref, TS, [], None)
    plan = lp.plan(np.array([0.5, 0.0]), ref + [0.5, 0, 0], TS, [], ring + [0.5, 0.0])
    # the slowed previous plan would cross the ring: downgraded to "hold" (documented)
    assert plan.diagnostics.fallback == "hold" and plan.diagnostics.failed
    np.testing.assert_allclose(plan.positions, [[0.5, 0.0]] * 11, atol=1e-12)
    lp = LocalPlanner(LocalPlannerSettings(fallback="previous_slow", fallback_speed_factor=0.5))
    lp.plan(np.zeros(2), ref, TS, [], None)
    pos, name = lp._fallback(np.array([1.0, 0.0]), ref[:, :2] + [1.0, 0.0], TS, [], None)
    assert name == "previous_slow"
    np.testing.assert_allclose(np.diff(pos[:, 0]), 0.25, atol=1e-6)   # previous steps at half speed


def test_non_finite_input_does_not_raise():
    lp = LocalPlanner()
    ref = np.full((11, 3), np.nan)
    plan = lp.plan(np.zeros(2), ref, TS, [], None)
    assert plan.diagnostics.failed and np.all(np.isfinite(plan.positions))


def test_v_min_with_binaries_and_heading_eq12():
    # heading_max_turn = pi with the tiny-step hold at 0.02 m: eq. (12) exactly (this plan steps
    # back and forth, 0.2 m steps)
    st = LocalPlannerSettings(v_min=0.4, v_max=1.5, heading_max_turn=math.pi, heading_min_step=0.02)
    lp = LocalPlanner(st)
    ref = np.column_stack([np.zeros(11), np.zeros(11), np.zeros(11)])   # "stay here"
    plan = lp.plan(np.zeros(2), ref, TS, [], None)
    steps = np.linalg.norm(np.diff(plan.positions, axis=0), axis=1)
    assert steps.min() >= 0.4 * TS - 1e-6
    d = np.diff(plan.positions, axis=0)
    psi = np.arctan2(d[:, 1], d[:, 0])
    # eq. (12) for the planned segments i >= 2; rows 0 and 1 take the first planned
    # segment's heading (the segment from the measured position is not used, see
    # headings_from_positions)
    np.testing.assert_allclose(np.cos(plan.eta_d[2:, 2] - psi[1:]), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.cos(plan.eta_d[:2, 2] - psi[1]), 1.0, atol=1e-9)


def test_heading_held_when_step_tiny():
    lp = LocalPlanner()
    ref = np.column_stack([np.zeros(6), np.zeros(6), np.full(6, 1.0)])
    plan = lp.plan(np.zeros(2), ref, TS, [], None)
    np.testing.assert_allclose(plan.positions, 0.0, atol=1e-9)
    np.testing.assert_allclose(plan.eta_d[:, 2], 1.0)


def test_lazy_and_full_model_agree():
    route = Route(np.array([[0.0, 0.0], [60.0, 0.0]]), speed=1.0)
    pts = point_masses(walls=[np.array([[0, 3.0], [60, 3.0]])], points=[[12.0, 0.2]], spacing=1.0)
    for lazy in (True, False):
        st = LocalPlannerSettings(lazy=lazy, side_window=-1, time_limit=60.0, mip_rel_gap=0.0,
                                  mip_abs_gap=1e-6)
        lead = LeaderPlanner(route)
        ref = lead.reference(5.0, None, 10, TS)
        plan = LocalPlanner(st).plan(np.array([5.0, 0.0]), ref, TS, [], pts)
        err = np.max(np.abs(ref[1:, :2] - plan.positions[1:]) @ np.array([[1, 0], [0, 1]]), axis=1)
        if lazy:
            cost_lazy = plan
        else:
            full = plan
    # the lazy plan is feasible for every point and no worse than the full polygon model
    d = np.linalg.norm(cost_lazy.positions[1:, None] - pts[None], axis=2)
    assert d.min() >= 1.5 - TOL
    def cost(p):
        nd = np.column_stack([np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)])
        return np.sum(np.max((ref[1:, :2] - p.positions[1:]) @ nd.T, axis=1))
    assert cost(cost_lazy) <= cost(full) + 1e-6
    assert cost_lazy.n_binaries <= full.n_binaries


def test_point_mass_helpers():
    w = points_from_polyline(np.array([[0.0, 0.0], [10.0, 0.0]]), spacing=3.0)
    assert len(w) == 5 and np.max(np.diff(w[:, 0])) <= 3.0 + 1e-12
    sq = points_from_polygon(np.array([[0, 0], [2, 0], [2, 2], [0, 2]]), spacing=1.0)
    assert len(sq) == 8
    assert len(point_masses(walls=[w], obstacles=[np.array([[0, 0], [2, 0], [2, 2], [0, 2]])],
                            points=[[5, 5]], spacing=3.0)) == 5 + 4 + 1


def test_timing_floor_np10_two_vessels_30_points():
    """Safety on the benchmark scenario; speed is measured by controllers.bench, not asserted."""
    lp = LocalPlanner(LocalPlannerSettings(time_limit=60.0))
    route = Route(np.array([[0.0, 0.0], [100.0, 0.0]]), speed=1.0)
    walls = point_masses(walls=[np.array([[-10, -5.0], [100, -5.0]]), np.array([[-10, 5.0], [100, 5.0]])])
    obj = np.array([[15.0, 0.3]])

    def others(t, N):
        tt = t + TS * np.arange(N + 1)
        return [np.column_stack([np.full(N + 1, 22.0), 16.0 - tt]),
                np.column_stack([-4.0 + tt, np.full(N + 1, -2.5)])]

    lead = LeaderPlanner(route)
    eta = np.zeros(3)
    for k in range(40):
        ref = lead.reference(k * TS, eta, 10, TS)
        d = np.linalg.norm(walls - eta[:2], axis=1)
        pts = np.vstack([obj, walls[np.argsort(d)[:29]]])
        plan = lp.plan(eta, ref, TS, others(k * TS, 10), pts)
        assert not plan.diagnostics.failed
        assert plan.diagnostics.solve_time_s < 10.0   # a bound on runaway only
        eta = plan.eta_d[1].copy()
        assert np.linalg.norm(pts - eta[:2], axis=1).min() >= 1.5 - TOL


@pytest.mark.parametrize("kwargs, field", [
    ({"d_safe_vessel": 0.0}, "d_safe_vessel"),
    ({"v_min": 2.0, "v_max": 1.5}, "v_min"),
    ({"objective_norm": "l2"}, "objective_norm"),
    ({"separation_sides": 3}, "separation_sides"),
    ({"fallback": "panic"}, "fallback"),
    ({"time_limit": 0.0}, "time_limit"),
    ({"max_rounds": 0}, "max_rounds"),
    ({"side_window": -2}, "side_window"),
])
def test_settings_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        LocalPlannerSettings(**kwargs)


def _hard_problem():
    """The object ahead on the route and another vessel coming alongside."""
    ref = np.column_stack([0.5 * np.arange(11), np.zeros(11), np.zeros(11)])
    obj = points_from_polygon(np.array([[2.5, -0.7], [4.0, -0.7], [4.0, 0.9], [2.5, 0.9]]), 1.0)
    tt = TS * np.arange(11)
    other = np.column_stack([-1.0 + 0.6 * tt, np.full(11, 2.2)])
    return ref, obj, [other]


def test_deterministic_budget_bit_identical():
    """The default budget is a work limit (node count, lazy rounds), not wall-clock time:
    two plans of the same problem are bit-identical, also when the node limit binds."""
    ref, obj, others = _hard_problem()
    for kw in ({}, {"max_nodes": 1}):
        outs = []
        for _ in range(2):
            lp = LocalPlanner(LocalPlannerSettings(**kw))
            p1 = lp.plan(np.zeros(2), ref, TS, others, obj)
            p2 = lp.plan(p1.positions[1], ref + [0.5, 0.0, 0.0], TS, [o + [0.3, 0.0] for o in others], obj)
            outs.append((p1, p2))
        for a, b in zip(outs[0], outs[1]):
            assert a.diagnostics.status == b.diagnostics.status
            assert not a.diagnostics.status.startswith("wallclock")
            np.testing.assert_array_equal(a.positions, b.positions)
            np.testing.assert_array_equal(a.eta_d, b.eta_d)
            assert a.n_binaries == b.n_binaries


def test_margin_kept_in_plans():
    ref, obj, others = _hard_problem()
    lp = LocalPlanner(LocalPlannerSettings(margin=0.3))
    plan = lp.plan(np.zeros(2), ref, TS, [], obj)
    assert not plan.diagnostics.failed
    d = np.linalg.norm(plan.positions[1:, None] - obj[None], axis=2)
    assert d.min() >= 1.8 - TOL


def test_recovery_when_inside_d_safe():
    """Measured position 1.0 m from a point (inside d_safe 1.5): the plan moves away (growing
    margin) instead of being infeasible, and reaches d_safe + margin within the horizon."""
    ref = np.column_stack([np.full(11, 0.0), 0.25 * np.arange(11), np.zeros(11)])
    q = np.array([[0.0, 1.0]])
    lp = LocalPlanner(LocalPlannerSettings(margin=0.3, v_recover=0.5))
    plan = lp.plan(np.zeros(2), ref, TS, [], q)
    assert not plan.diagnostics.failed and plan.diagnostics.fallback is None
    d = np.linalg.norm(plan.positions - q, axis=1)
    i = np.arange(11)
    assert np.all(d[1:] >= np.minimum(1.8, 1.0 - 0.02 + 0.25 * i[1:]) - TOL)
    assert d[-1] >= 1.8 - TOL


def test_escalation_never_deadlocks():
    """Boxed in for several steps: after escalate_after fallbacks the planner escalates to a
    plan that makes progress (other vessels only, static points ignored)."""
    ring = 1.0 * np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 12, endpoint=False)),
                                  np.sin(np.linspace(0, 2 * np.pi, 12, endpoint=False))])
    ref = np.column_stack([0.5 * np.arange(11), np.zeros(11), np.zeros(11)])
    lp = LocalPlanner(LocalPlannerSettings(fallback="hold", escalate_after=2, v_recover=0.0,
                                           d_safe_obstacle=1.5, recover_deviation=0.5))
    names = []
    for _ in range(4):
        plan = lp.plan(np.zeros(2), ref, TS, [], ring)
        names.append(plan.diagnostics.fallback)
    assert names[:2] == ["hold", "hold"]
    assert names[2] in ("vessels_only", "global_clipped")
    assert np.linalg.norm(plan.positions[-1]) > 1.0   # progress


def test_reversing_step_keeps_heading_eq12_otherwise():
    from controllers.guidance.local_planner import headings_from_positions

    # forward (north) 3 steps, a 60 deg turn, then a step backwards (south-west-ish)
    pos = np.array([[0, 0], [0.5, 0], [1.0, 0], [1.5, 0], [1.75, 0.433], [1.25, 0.433]])
    held = headings_from_positions(pos, 0.0, 0.02, max_turn=math.pi / 2)
    exact = headings_from_positions(pos, 0.0, 0.02, max_turn=math.pi)
    np.testing.assert_allclose(held[:5], [0, 0, 0, 0, math.pi / 3], atol=1e-3)  # eq. (12)
    assert abs(held[5] - math.pi / 3) < 1e-3          # the backward step keeps the heading
    assert abs(math.cos(exact[5] - math.pi)) > 0.999  # eq. (12) exactly: turned round
    # the planner's default is pi/4 (test_kinked_plan_keeps_heading_gradual_turn_followed)
    assert LocalPlannerSettings().heading_max_turn == pytest.approx(math.pi / 4)


def test_kinked_plan_keeps_heading_gradual_turn_followed():
    """The default pi/4: a sideways kink of the plan (the square separation polygon's axis-aligned
    detours) keeps the heading, so the vessel crabs past; a turn made in steps of <= 45 deg is
    followed step by step, as eq. (12) gives it."""
    from controllers.guidance.local_planner import headings_from_positions

    mt = LocalPlannerSettings().heading_max_turn
    # east, then one step north (a 90 deg kink), then east again
    kink = np.array([[0, 0], [0.5, 0], [1.0, 0], [1.5, 0], [1.5, 0.5], [2.0, 0.5], [2.5, 0.5]])
    held = headings_from_positions(kink, 0.0, 0.02, max_turn=mt)
    np.testing.assert_allclose(held, 0.0, atol=1e-12)          # the hull keeps pointing east
    old = headings_from_positions(kink, 0.0, 0.02, max_turn=math.pi / 2)
    assert abs(old[4] - math.pi / 2) < 1e-9                    # pi/2 turned the hull north
    # a 90 deg turn in three steps of 30 deg: followed by every step
    ang = np.radians([0, 0, 0, 30, 60, 90, 90])
    pos = np.vstack([[0.0, 0.0], np.cumsum(0.5 * np.column_stack([np.cos(ang), np.sin(ang)]), axis=0)])
    turn = headings_from_positions(pos, 0.0, 0.02, max_turn=mt)
    np.testing.assert_allclose(turn[3:], np.radians([0, 30, 60, 90, 90]), atol=1e-9)
    # a 90 deg route corner: the plan's steps turn with the global reference's heading, so the
    # hull turns at the corner (heading_follow_reference); compared with the held heading
    # alone it would keep pointing east
    corner = np.array([[0, 0], [0.5, 0], [1.0, 0], [1.5, 0], [1.5, 0.5], [1.5, 1.0], [1.5, 1.5]])
    ref_psi = np.array([0, 0, 0, 0, np.pi / 2, np.pi / 2, np.pi / 2])
    np.testing.assert_allclose(headings_from_positions(corner, 0.0, 0.02, mt, ref_psi)[4:], np.pi / 2, atol=1e-12)
    np.testing.assert_allclose(headings_from_positions(corner, 0.0, 0.02, mt)[4:], 0.0, atol=1e-12)
    # through the planner: a reference turning the corner gives the hull the new heading
    ref = np.column_stack([corner, ref_psi])[:, :3].astype(float)
    for follow, want in ((True, np.pi / 2), (False, 0.0)):
        lp = LocalPlanner(LocalPlannerSettings(heading_follow_reference=follow))
        plan = lp.plan(np.zeros(2), ref, TS, [], None)
        assert plan.diagnostics.status.startswith("optimal (reference feasible)")
        assert abs(math.remainder(plan.eta_d[-1, 2] - want, 2 * math.pi)) < 1e-9, (follow, plan.eta_d[:, 2])


def test_smoothing_weight_option_smooths_and_stays_safe():
    from controllers.guidance.local_planner import _norm_dirs, _second_diff_norm

    ref, obj, others = _hard_problem()
    rough = LocalPlanner(LocalPlannerSettings()).plan(np.zeros(2), ref, TS, others, obj)
    smooth = LocalPlanner(LocalPlannerSettings(smoothing_weight=0.2)).plan(np.zeros(2), ref, TS,
                                                                           others, obj)
    ND = _norm_dirs("octagon")
    for plan in (rough, smooth):
        assert not plan.diagnostics.failed
        d_obj = np.min(np.linalg.norm(plan.positions[1:, None, :] - obj[None, :, :2], axis=2))
        assert d_obj >= 1.5 - TOL
    assert (_second_diff_norm(smooth.positions, ND).sum()
            <= _second_diff_norm(rough.positions, ND).sum() + 1e-6)


@pytest.mark.parametrize("kwargs, field", [
    ({"heading_max_turn": 0.0}, "heading_max_turn"),
    ({"heading_max_turn": 3.5}, "heading_max_turn"),
    ({"heading_follow_reference": "yes"}, "heading_follow_reference"),
    ({"smoothing_weight": -0.1}, "smoothing_weight"),
])
def test_new_settings_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        LocalPlannerSettings(**kwargs)
