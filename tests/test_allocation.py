"""Predictive thrust allocation: the exact form (exactness, bounds, softening, known answers),
the soft form (known answers, the change-of-force weight, the lag model), settings."""

from __future__ import annotations

import numpy as np
import pytest

from _closed_loop import load_params
from controllers.allocation import AllocationSettings, PredictiveAllocator, lag_matrices, wrench_box

PARAMS = load_params()
B = PARAMS.B
EXACT = AllocationSettings(mode="exact")


def _in_bounds(u: np.ndarray) -> bool:
    return bool(np.all(u >= PARAMS.u_min - 1e-6) and np.all(u <= PARAMS.u_max + 1e-6))


def test_known_answer_min_norm_surge():
    alloc = PredictiveAllocator(PARAMS, AllocationSettings(mode="exact", wd_diag=(0, 0, 0, 0)))
    F = 12.0
    u, diag = alloc.allocate(np.array([[F, 0.0, 0.0]]), np.zeros(4))
    np.testing.assert_allclose(u[0], [F / 2, F / 2, 0.0, 0.0], atol=1e-9)
    assert not diag.failed


def test_known_answer_min_norm_general():
    # W = I, W_d = 0, no bound active: the answer is the pseudo-inverse B^+ tau
    alloc = PredictiveAllocator(PARAMS, AllocationSettings(mode="exact", wd_diag=(0, 0, 0, 0)))
    tau = np.array([[3.0, -2.0, 1.5], [1.0, 4.0, -0.5]])
    u, _ = alloc.allocate(tau, np.zeros(4))
    np.testing.assert_allclose(u, tau @ np.linalg.pinv(B).T, atol=1e-6)


def test_exact_wrench_when_feasible_and_bounds():
    rng = np.random.default_rng(7)
    alloc = PredictiveAllocator(PARAMS, EXACT)
    lo, hi = wrench_box(PARAMS, 0.3)
    u_prev = np.zeros(4)
    for _ in range(50):
        tau = rng.uniform(lo, hi, size=(20, 3))
        u, diag = alloc.allocate(tau, u_prev)
        assert not diag.failed
        np.testing.assert_allclose(u @ B.T, tau, atol=1e-9)
        assert _in_bounds(u)
        u_prev = u[0]


def test_exact_wrench_with_active_bounds():
    # inside the reachable set but needing one thruster at its limit
    alloc = PredictiveAllocator(PARAMS, EXACT)
    tau = np.array([[39.0, 0.0, 0.0]])  # u1 + u2 = 39 with u1, u2 <= 20
    u, diag = alloc.allocate(tau, np.zeros(4))
    np.testing.assert_allclose(B @ u[0], tau[0], atol=1e-9)
    assert _in_bounds(u) and not diag.failed


def test_rate_weight_pulls_towards_previous_thrust():
    # tau = [0, 0, 0] has the null-space family u = z [1, -1, -2, 2]; W_d >> W picks z
    # close to the previous thrust's null-space component
    alloc = PredictiveAllocator(PARAMS, AllocationSettings(mode="exact", w_diag=(1e-3,) * 4, wd_diag=(1.0,) * 4))
    n = np.array([1.0, -1.0, -2.0, 2.0])
    u, _ = alloc.allocate(np.zeros((1, 3)), 2.0 * n)
    # analytic: z = wd n'n 2 / ((w + wd) n'n) = 2 / 1.001
    np.testing.assert_allclose(u[0], (2.0 / 1.001) * n, atol=1e-5)


def test_infeasible_is_softened_without_exception():
    alloc = PredictiveAllocator(PARAMS, EXACT)
    tau = np.array([[100.0, 0.0, 0.0], [0.0, 0.0, 60.0], [5.0, 0.0, 0.0]])
    u, diag = alloc.allocate(tau, np.zeros(4))
    assert not diag.failed and "softened" in diag.status
    assert _in_bounds(u)
    np.testing.assert_allclose(u[0], [20.0, 20.0, 0.0, 0.0], atol=1e-4)  # as close as possible
    assert B[2] @ u[1] == pytest.approx(0.45 * 40 + 0.225 * 40, abs=1e-3)  # max yaw moment
    np.testing.assert_allclose(B @ u[2], tau[2], atol=1e-4)  # feasible rows still exact


def test_bad_input_falls_back():
    alloc = PredictiveAllocator(PARAMS, EXACT)
    u, diag = alloc.allocate(np.array([[np.nan, 0.0, 0.0]]), np.zeros(4))
    assert diag.failed and diag.fallback == "clipped_pseudoinverse"
    assert u.shape == (1, 4) and np.all(np.isfinite(u))


def test_wrench_box_is_always_reachable():
    rng = np.random.default_rng(3)
    lo, hi = wrench_box(PARAMS, 0.3)
    corners = np.array([[sx, sy, sn] for sx in (-1, 1) for sy in (-1, 1) for sn in (-1, 1)]) * hi
    alloc = PredictiveAllocator(PARAMS, EXACT)
    u, diag = alloc.allocate(np.vstack([corners, rng.uniform(lo, hi, (8, 3))]), np.zeros(4))
    assert "softened" not in diag.status
    np.testing.assert_allclose(u @ B.T, np.vstack([corners, u[8:] @ B.T]), atol=1e-9)


@pytest.mark.parametrize("field, value", [
    ("w_diag", (1.0, 1.0, 1.0)), ("wd_diag", (1.0, 1.0, 1.0, -1.0)), ("slack_weight", 0.0),
    ("eps", 0.0), ("max_iter", 0), ("polish", "yes"), ("mode", "hard"), ("wrench_weight", (1.0, 0.0, 1.0)),
    ("lag_time_constant", -0.1),
])
def test_settings_validation(field, value):
    with pytest.raises(ValueError, match=f"AllocationSettings.{field}"):
        AllocationSettings(**{field: value})


# ----------------------------------------------------------------------------- soft form

def _demand_sequence(K: int = 140) -> np.ndarray:
    """A fixed demand sequence: smooth parts, steps and noise, inside the wrench box."""
    rng = np.random.default_rng(1)
    t = np.arange(K) * 0.5
    d = np.column_stack([8 * np.sin(0.3 * t) + 3 * np.sign(np.sin(0.11 * t)), 4 * np.sin(0.21 * t + 1),
                         1.5 * np.sin(0.5 * t) + 0.5 * np.sign(np.sin(0.07 * t))])
    return d + rng.normal(0.0, [1.0, 1.0, 0.3], d.shape)


def _receding(settings: AllocationSettings, demand: np.ndarray, K: int = 120, N: int = 20):
    """Receding horizon on a known demand sequence: (thrust change KPI eq. 37, wrench RMSE)."""
    alloc = PredictiveAllocator(PARAMS, settings, 0.5)
    u, out = np.zeros(4), []
    for k in range(K):
        U, diag = alloc.allocate(demand[k:k + N], u)
        assert not diag.failed and _in_bounds(U)
        u = U[0]
        out.append(u)
    U = np.array(out)
    return (float(np.sqrt(np.sum(np.diff(U, axis=0) ** 2))),
            float(np.sqrt(np.mean(np.sum((U @ B.T - demand[:K]) ** 2, axis=1)))))


def test_soft_known_answer_without_change_weight():
    # one step, W_d = 0, no bound active: u = (B' W_tau B + W)^-1 B' W_tau tau
    st = AllocationSettings(wd_diag=(0, 0, 0, 0), w_diag=(1, 2, 1, 0.5), wrench_weight=(40, 30, 100))
    tau = np.array([6.0, -3.0, 1.2])
    u, diag = PredictiveAllocator(PARAMS, st).allocate(tau[None, :], np.zeros(4))
    Wt, W = np.diag(st.wrench_weight), np.diag(st.w_diag)
    np.testing.assert_allclose(u[0], np.linalg.solve(B.T @ Wt @ B + W, B.T @ Wt @ tau), atol=1e-9)
    assert "unconstrained" in diag.status


def test_soft_respects_bounds_on_unreachable_demand():
    alloc = PredictiveAllocator(PARAMS, AllocationSettings())
    u, diag = alloc.allocate(np.array([[100.0, 0.0, 0.0], [0.0, 0.0, 60.0]]), np.zeros(4))
    assert not diag.failed and _in_bounds(u)
    assert u[0, 0] == pytest.approx(20.0, abs=1e-3) and u[0, 1] == pytest.approx(20.0, abs=1e-3)


def test_change_weight_lowers_thrust_change_monotonically():
    """The soft form trades the wrench error against the change of force: raising W_d lowers
    the thrust change on a fixed demand sequence monotonically (and raises the wrench error).
    In the exact form the same W_d moves only the null-space direction: measured thrust
    change 19.017 N at W_d = 1 and at W_d = 10 (identical to 1e-12)."""
    demand = _demand_sequence()
    weights = [0.0, 1.0, 4.0, 10.0, 40.0, 100.0]
    runs = [_receding(AllocationSettings(wd_diag=(w,) * 4), demand) for w in weights]
    change = [r[0] for r in runs]
    err = [r[1] for r in runs]
    assert all(b < a for a, b in zip(change, change[1:])), change   # measured 18.8 ... 9.6 N
    assert all(b > a for a, b in zip(err, err[1:])), err
    assert change[-1] < 0.6 * change[0]
    exact = [_receding(AllocationSettings(mode="exact", wd_diag=(w,) * 4), demand)[0] for w in (1.0, 10.0)]
    assert exact[1] == pytest.approx(exact[0], rel=1e-6)


def _lag_plant(f: np.ndarray, u: np.ndarray, T: float, ts: float = 0.5, n: int = 2000):
    """Exact first-order lag over one step with u held: (f at the end, average f)."""
    a = np.exp(-ts / T)
    f_end = u + (f - u) * a
    f_avg = u + (f - u) * (T / ts) * (1 - a)
    return f_end, f_avg


def test_lag_matrices_match_the_first_order_lag():
    T, ts, N = 0.15, 0.5, 6
    G, h, a = lag_matrices(N, ts, T)
    rng = np.random.default_rng(4)
    U = rng.uniform(-20, 20, (N, 4))
    f0 = rng.uniform(-5, 5, 4)
    f, avg = f0.copy(), []
    for i in range(N):
        f, fa = _lag_plant(f, U[i], T, ts)
        avg.append(fa)
    np.testing.assert_allclose(G @ U + np.outer(h, f0), np.array(avg), atol=1e-9)
    assert a == pytest.approx(np.exp(-ts / T))
    G0, h0, a0 = lag_matrices(N, ts, 0.0)
    np.testing.assert_array_equal(G0, np.eye(N))
    np.testing.assert_array_equal(h0, np.zeros(N))


def test_lag_model_tracks_a_step_faster():
    """Thrusters with a 0.15 s first-order lag (the field plant's), a step in the wrench
    demand at k = 1: the average wrench delivered over each step reaches the demand faster
    when the allocation knows the lag (it commands ahead of it). Measured (defaults): first
    step after the step 88 % of the steady value with the lag model, 68 % without."""
    T, N = 0.15, 20
    tau = np.array([10.0, 0.0, 2.0])
    delivered = {}
    for lag in (0.0, T):
        alloc = PredictiveAllocator(PARAMS, AllocationSettings(lag_time_constant=lag), 0.5)
        u, f, out = np.zeros(4), np.zeros(4), []
        for k in range(10):
            dem = np.tile(tau, (N, 1)) if k >= 1 else np.zeros((N, 3))
            U, diag = alloc.allocate(dem, u)
            assert not diag.failed
            u = U[0]
            f, f_avg = _lag_plant(f, u, T)
            out.append(B @ f_avg)
        delivered[lag] = np.array(out)
    final = delivered[0.0][-1]
    err = {lag: np.linalg.norm(d - final, axis=1) for lag, d in delivered.items()}
    assert err[T][1] < 0.5 * err[0.0][1]                      # the first step after the demand
    assert np.sum(err[T][1:] ** 2) < 0.5 * np.sum(err[0.0][1:] ** 2)
    np.testing.assert_allclose(delivered[T][-1], final, atol=1e-3)   # same steady state


def test_lag_state_resets():
    st = AllocationSettings(lag_time_constant=0.15)
    alloc = PredictiveAllocator(PARAMS, st)
    dem = np.tile([5.0, 1.0, 0.5], (5, 1))
    first = [alloc.allocate(dem, np.full(4, float(k)))[0] for k in range(4)]
    assert np.any(alloc.delivered_estimate != 0)
    alloc.reset()
    np.testing.assert_array_equal(alloc.delivered_estimate, np.zeros(4))
    again = [alloc.allocate(dem, np.full(4, float(k)))[0] for k in range(4)]
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)


def test_exact_mode_refuses_a_lag_model():
    with pytest.raises(ValueError, match="lag_time_constant"):
        AllocationSettings(mode="exact", lag_time_constant=0.15)
