"""Leader planner (2a) and follower planner eq. (14)-(16)."""

import math

import numpy as np
import pytest

from controllers.guidance import (FollowerPlanner, FollowerSettings, LeaderPlanner, LeaderSettings,
                                  Route)
from controllers.protocol import Message

TS = 0.5


def test_open_route_speed_and_clean_stop():
    route = Route(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]), speed=1.0)
    lp = LeaderPlanner(route, LeaderSettings(stop_distance=4.0))
    ref = lp.reference(0.0, None, 10, TS)
    # constant speed along the first leg: 0.5 m per step, heading north (0 rad)
    np.testing.assert_allclose(np.diff(ref[:, 0]), 0.5, atol=1e-12)
    np.testing.assert_allclose(ref[:, 2], 0.0, atol=1e-12)
    # after the corner (heading half-width 0.5 m) the heading is east (+pi/2)
    ref = lp.reference(12.0, None, 4, TS)
    np.testing.assert_allclose(ref[:, 0], 10.0, atol=1e-12)
    np.testing.assert_allclose(ref[:, 2], math.pi / 2, atol=1e-12)
    # stop ramp: cruise ends at s = 16 m (t = 16 s); constant deceleration a = v^2/(2*4)
    # reaches the end s = 20 m at t = 16 + 8 = 24 s with zero speed
    assert lp.arc_at_time(16.0) == pytest.approx(16.0)
    assert lp.arc_at_time(20.0) == pytest.approx(16.0 + 4.0 - 0.5 * 0.125 * 16.0)
    assert lp.arc_at_time(24.0) == pytest.approx(20.0)
    ref = lp.reference(23.0, None, 10, TS)
    np.testing.assert_allclose(ref[-1, :2], [10.0, 10.0], atol=1e-12)
    steps = np.linalg.norm(np.diff(ref[:, :2], axis=0), axis=1)
    assert np.all(np.diff(steps) <= 1e-12)           # speed ramps down monotonically
    assert steps[-1] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(ref[:, 2], math.pi / 2, atol=1e-12)  # heading kept at the end
    ref = lp.reference(100.0, None, 5, TS)
    np.testing.assert_allclose(ref, np.tile([10.0, 10.0, math.pi / 2], (6, 1)), atol=1e-12)
    assert lp.status == "finished"


def test_closed_route_wraps_and_heading_is_continuous():
    sq = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    route = Route(sq, speed=2.0, closed=True)
    assert route.length == pytest.approx(40.0)
    lp = LeaderPlanner(route, LeaderSettings(start_time=0.0))
    ref = lp.reference(19.0, None, 4, TS)    # s = 38 .. 42 m: across the start point
    np.testing.assert_allclose(ref[:, :2], [[0, 2], [0, 1], [0, 0], [1, 0], [2, 0]], atol=1e-12)
    ref = lp.reference(0.0, None, 200, TS)   # 200 m = 5 laps: heading unwrapped
    assert np.max(np.abs(np.diff(ref[:, 2]))) < math.pi / 2 + 1e-9
    assert ref[-1, 2] - ref[0, 2] == pytest.approx(5 * 2 * math.pi, abs=1e-9)


def test_projection_mode_starts_at_the_vessel():
    route = Route(np.array([[0.0, 0.0], [50.0, 0.0]]), speed=1.0)
    lp = LeaderPlanner(route, LeaderSettings(advance="projection"))
    ref = lp.reference(100.0, np.array([7.3, 1.0, 0.0]), 4, TS)
    np.testing.assert_allclose(ref[:, 0], 7.3 + 0.5 * np.arange(5), atol=1e-12)
    np.testing.assert_allclose(ref[:, 1], 0.0, atol=1e-12)


def _leader_msg(t, x, y, psi, pred=None):
    if pred is None:
        pred = np.array([[x, y]])
    return Message("L", t, np.array([x, y, psi]), np.asarray(pred, float),
                   np.full(len(pred), psi), TS)


def test_eq16_hand_example_with_offset_change():
    """Leader sails east (psi = pi/2) at 1 m/s along y = t; headway 1.0 s -> n1j = 2."""
    st = FollowerSettings(headway=1.0, offset=2.0, offset_rate=0.5, history_length=30.0, spacing="time")
    fp = FollowerPlanner("L", st)
    psi = math.pi / 2
    for k in range(0, 9):                         # history t = 0 .. 4 s
        t = k * TS
        pred = np.column_stack([np.zeros(4), t + TS * np.arange(4)])   # 3 steps of prediction
        fp.update([_leader_msg(t, 0.0, t, psi, pred)])
        ref = fp.reference(t, None, 3, TS)
    # t = 4 s, i = 0..3 -> a = k + i - 2: tau = 3.0, 3.5 (history), 4.0 (history = newest),
    # 4.5 (prediction). R2(pi/2) [0, 2] = [-2, 0]: offset to starboard of an east-going leader
    # is south (x = -2).
    np.testing.assert_allclose(ref[:, 0], -2.0, atol=1e-12)
    np.testing.assert_allclose(ref[:, 1], [3.0, 3.5, 4.0, 4.5], atol=1e-12)
    np.testing.assert_allclose(ref[:, 2], psi, atol=1e-12)
    # change of offset to -1 m at t = 4 s; rate 0.5 m/s -> -0.25 m per step
    fp.set_formation(offset=-1.0)
    t = 4.5
    fp.update([_leader_msg(t, 0.0, t, psi, np.column_stack([np.zeros(4), t + TS * np.arange(4)]))])
    ref = fp.reference(t, None, 3, TS)
    # offset used: now 2 - 0.25 = 1.75; along the horizon 1.5, 1.25, 1.0 (ramp continued)
    np.testing.assert_allclose(ref[:, 0], [-1.75, -1.5, -1.25, -1.0], atol=1e-12)
    np.testing.assert_allclose(ref[:, 1], [3.5, 4.0, 4.5, 5.0], atol=1e-12)
    for k in range(10, 22):
        t = k * TS
        fp.update([_leader_msg(t, 0.0, t, psi)])
        ref = fp.reference(t, None, 3, TS)
    assert fp.offset == pytest.approx(-1.0, abs=1e-12)
    np.testing.assert_allclose(ref[:, 0], 1.0, atol=1e-12)


def test_headway_rate_limit_and_rounding():
    fp = FollowerPlanner("L", FollowerSettings(headway=1.0, offset=0.0, headway_rate=0.2, spacing="time"))
    for k in range(41):
        t = k * TS
        fp.update([_leader_msg(t, t, 0.0, 0.0)])   # leader north at 1 m/s
    fp.reference(20.0, None, 2, TS)
    fp.set_formation(headway=2.0)
    ref = fp.reference(20.5, None, 2, TS)  # no new message: prediction policy extrapolates
    # headway after 0.5 s: 1.1 s -> rounded to 1.0 s (eq. 14); row 2 uses 1.3 s -> 1.5 s
    assert fp.headway == pytest.approx(1.1)
    np.testing.assert_allclose(ref[:, 0], [19.5, 20.0, 20.0], atol=1e-12)


def test_missing_history_uses_oldest_pose_and_no_leader_holds():
    fp = FollowerPlanner("L", FollowerSettings(headway=5.0, offset=2.0, spacing="time"))
    ref = fp.reference(0.0, np.array([1.0, 2.0, 0.3]), 3, TS)
    assert fp.status == "no_leader"
    np.testing.assert_allclose(ref, np.tile([1.0, 2.0, 0.3], (4, 1)))
    fp.update([_leader_msg(0.0, 10.0, 0.0, 0.0)])
    fp.update([_leader_msg(0.5, 10.5, 0.0, 0.0)])
    ref = fp.reference(0.5, None, 3, TS)
    assert fp.status == "short_history"
    np.testing.assert_allclose(ref[:, :2], [[10.0, 2.0]] * 4, atol=1e-12)


def test_stale_predictions_extrapolate_or_hold():
    for policy in ("extrapolate", "hold"):
        fp = FollowerPlanner("L", FollowerSettings(headway=0.0, offset=0.0, prediction_policy=policy, spacing="time",
                                                   max_prediction_age=0.4))
        fp.update([_leader_msg(0.0, 10.0, 0.0, 0.0, [[10.0, 0.0], [10.5, 0.0]])])
        fp.update([_leader_msg(0.5, 10.5, 0.0, 0.0, [[10.5, 0.0], [11.0, 0.0]])])
        ref = fp.reference(1.0, None, 2, TS)   # prediction age 0.5 s > 0.4: stale -> history only
        if policy == "extrapolate":
            np.testing.assert_allclose(ref[:, 0], [11.0, 11.5, 12.0], atol=1e-12)
        else:
            np.testing.assert_allclose(ref[:, 0], [10.5, 10.5, 10.5], atol=1e-12)


@pytest.mark.parametrize("cls, kwargs, field", [
    (LeaderSettings, {"advance": "teleport"}, "advance"),
    (LeaderSettings, {"stop_distance": -1.0}, "stop_distance"),
    (FollowerSettings, {"headway_rate": 1.0}, "headway_rate"),
    (FollowerSettings, {"offset_rate": 0.0}, "offset_rate"),
    (FollowerSettings, {"prediction_policy": "guess"}, "prediction_policy"),
    (Route, {"waypoints": np.zeros((1, 2))}, "waypoints"),
    (Route, {"waypoints": np.array([[0, 0], [1, 0]]), "speed": 0.0}, "speed"),
])
def test_settings_validation(cls, kwargs, field):
    with pytest.raises(ValueError, match=field):
        cls(**kwargs)


def test_settings_accept_plain_yaml_values():
    s = FollowerSettings(headway=5, offset=-2, headway_rate=0.1)
    assert isinstance(s.headway, float) and s.offset == -2.0


def test_unwrap_is_numpys_bit_for_bit():
    """``controllers.guidance._util.unwrap`` (the guidance's fast unwrap of short sequences)
    gives ``np.unwrap``'s result exactly: random walks of every scale, jumps of exactly
    +-pi and multiples of it (numpy's boundary rule), lengths 0-40 and a long one."""
    import math

    from controllers.guidance._util import unwrap

    rng = np.random.default_rng(3)
    for k in range(3000):
        n = int(rng.integers(0, 41))
        a = rng.normal(0, rng.choice([0.5, 3.0, 10.0]), n).cumsum() * rng.choice([1.0, 1e-3, 100.0])
        if n and k % 4 == 0:
            a[rng.integers(0, n)] += math.pi * rng.choice([1, -1, 2, 3])
        if n > 1 and k % 7 == 0:
            a[1] = a[0] + math.pi * rng.choice([1, -1])        # a step of exactly +-pi
        np.testing.assert_array_equal(unwrap(a), np.unwrap(a))
    a = rng.normal(0, 3, 1000)
    np.testing.assert_array_equal(unwrap(a), np.unwrap(a))


def test_unwrap_near_is_the_numpy_form_bit_for_bit():
    """``unwrap_near`` (Python floats for short sequences) against its numpy form: random
    sequences and references, references exactly an odd multiple of pi away (Python's round
    and numpy's both round half to even), an empty sequence, a NaN reference."""
    import math

    from controllers.guidance._util import unwrap_near

    def numpy_form(angles, ref):
        a = np.unwrap(np.asarray(angles, dtype=float))
        return a - 2 * np.pi * np.round((a[0] - ref) / (2 * np.pi)) if a.size else a

    rng = np.random.default_rng(4)
    for k in range(3000):
        n = int(rng.integers(0, 30))
        a = rng.normal(0, rng.choice([0.5, 3.0, 20.0]), n).cumsum()
        ref = float(rng.normal(0, rng.choice([1.0, 10.0, 100.0])))
        if n and k % 9 == 0:
            ref = float(a[0] - math.pi * rng.choice([1, -1, 3, 5]))
        if k == 5:
            ref = float("nan")
        np.testing.assert_array_equal(unwrap_near(a, ref), numpy_form(a, ref))
