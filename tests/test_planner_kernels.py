"""The local planner's compiled checks (controllers/guidance/planner_kernels.py) give the
answers of the numpy form they replaced: ``_clear_of_all_numpy`` and
``_within_reach_numpy`` below are that form, verbatim from
controllers/guidance/local_planner.py before the change. They are compared on random plans,
corridor boxes, static points (radius 0 and circles), other vessels' predictions (shorter
than the plan too), margins, v_min on and off, NaN rows, and on cases built to sit exactly
at a threshold."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.guidance.local_planner import LocalPlanner, LocalPlannerSettings, _dirs, _split_points


def _clear_of_all_numpy(self, c, blo, bhi, ts, others, static_points, reach) -> bool:
    st = self.settings
    steps = np.diff(c, axis=0)
    vcap = st.v_max * ts * math.cos(math.pi / st.speed_sides)
    if np.max(steps @ _dirs(st.speed_sides).T) > vcap + 1e-7 or np.any(c < blo - 1e-7) or np.any(c > bhi + 1e-7):
        return False
    if st.v_min > 0 and np.min(np.hypot(steps[:, 0], steps[:, 1])) < st.v_min * ts - 1e-7:
        return False
    N = len(c) - 1
    if static_points is not None and len(static_points):
        P, rad = _split_points(static_points)
        need = st.d_safe_obstacle + st.margin + rad
        dx, dy = P[:, 0] - c[0, 0], P[:, 1] - c[0, 1]
        near = np.hypot(dx, dy) < reach + need + 1e-6
        if near.any():
            Pn, nn = P[near], need[near]
            d = np.hypot(c[1:, None, 0] - Pn[None, :, 0], c[1:, None, 1] - Pn[None, :, 1])
            if not np.all(d >= nn[None, :] - 1e-7):
                return False
    step = np.arange(1, N + 1)
    for j, o in enumerate(others):
        o = np.asarray(o, dtype=float).reshape(-1, 2)
        if len(o) == 0:
            continue
        q = o[np.minimum(step, len(o) - 1)]
        d = np.hypot(c[1:, 0] - q[:, 0], c[1:, 1] - q[:, 1])
        if not np.all(d >= st.d_safe_vessel + st.margin + self._extra_of(j) - 1e-7):
            return False
    return True


def _within_reach_numpy(self, p0, N, ts, others, mask=None) -> bool:
    st = self.settings
    p0 = np.asarray(p0, dtype=float)[:2]
    reach = st.v_max * ts * max(N, 0) + st.d_safe_vessel + st.margin + 2.0 * st.plan_consistency
    for j, o in enumerate(others):
        if mask is not None and not mask[j]:
            continue
        o = np.asarray(o, dtype=float).reshape(-1, 2)[:N + 1]
        if len(o) and np.all(np.isfinite(o)) and np.min(np.linalg.norm(o - p0, axis=1)) < reach + self._extra_of(j):
            return True
    return False


def _case(rng):
    N = int(rng.choice([1, 2, 5, 10, 20]))
    ts = float(rng.choice([0.5, 0.25]))
    st = LocalPlannerSettings(v_min=float(rng.choice([0.0, 0.1])), margin=float(rng.choice([0.0, 0.2])))
    lp = LocalPlanner(st)
    p0 = rng.normal(0, 5, 2)
    c = p0 + np.vstack([np.zeros((1, 2)), np.cumsum(rng.normal(0, st.v_max * ts * 0.45, (N, 2)), axis=0)])
    if rng.random() < 0.1:
        c[int(rng.integers(1, N + 1))] = np.nan
    half = rng.uniform(0.5, 8.0)
    blo, bhi = c - rng.uniform(0, half, c.shape), c + rng.uniform(0, half, c.shape)
    if rng.random() < 0.3:
        blo[int(rng.integers(0, N + 1))] += half        # a row outside its box
    n_o = int(rng.integers(0, 4))
    others = [c[int(rng.integers(0, N + 1))] + rng.normal(0, 3, (int(rng.integers(0, N + 2)), 2)) for _ in range(n_o)]
    lp._extra = rng.uniform(0, 1, n_o)
    sp = None
    if rng.random() < 0.8:
        M = int(rng.integers(1, 30))
        sp = c[int(rng.integers(0, N + 1))] + rng.normal(0, 4, (M, 2))
        if rng.random() < 0.3:
            sp = np.column_stack([sp, rng.uniform(0, 1.5, M)])
    reach = st.v_max * ts * N
    return lp, c, blo, bhi, ts, others, sp, reach, p0, N


@pytest.mark.parametrize("seed", range(4))
def test_clear_of_all_is_the_numpy_form(seed):
    rng = np.random.default_rng(300 + seed)
    answers = set()
    for _ in range(400):
        lp, c, blo, bhi, ts, others, sp, reach, p0, N = _case(rng)
        want = _clear_of_all_numpy(lp, c, blo, bhi, ts, others, sp, reach)
        assert lp._clear_of_all(c, blo, bhi, ts, others, sp, reach) == want
        answers.add(want)
        mask = rng.random(len(others)) < 0.7
        for m in (None, mask):
            assert lp._vessel_within_reach(p0, N, ts, others, m) == _within_reach_numpy(lp, p0, N, ts, others, m)
    assert answers == {True, False}                  # both answers were exercised


def test_clear_of_all_at_the_thresholds():
    """A plan exactly d_safe + margin + extra - 1e-7 from another vessel's prediction passes,
    a hair closer fails; a static point exactly at its need passes; the kernels and the
    numpy form agree on each."""
    st = LocalPlannerSettings()
    lp = LocalPlanner(st)
    lp._extra = np.array([0.3])
    ts, N = 0.5, 4
    c = np.column_stack([0.4 * np.arange(N + 1), np.zeros(N + 1)])
    blo, bhi = c - 1.0, c + 1.0
    thr = st.d_safe_vessel + st.margin + 0.3
    for dy, ok in ((thr, True), (thr - 1e-7, True), (thr - 1e-6, False)):
        o = c + np.array([0.0, dy])
        assert lp._clear_of_all(c, blo, bhi, ts, [o], None, 2.0) is ok
        assert _clear_of_all_numpy(lp, c, blo, bhi, ts, [o], None, 2.0) is ok
    need = st.d_safe_obstacle + st.margin
    sp = np.array([[c[2, 0], need]])
    assert lp._clear_of_all(c, blo, bhi, ts, [], sp, 2.0) is True
    sp2 = np.array([[c[2, 0], need - 1e-6]])
    assert lp._clear_of_all(c, blo, bhi, ts, [], sp2, 2.0) is False
    assert _clear_of_all_numpy(lp, c, blo, bhi, ts, [], sp2, 2.0) is False
