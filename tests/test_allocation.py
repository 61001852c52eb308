"""Predictive thrust allocation: exactness, bounds, softening, known answers, settings."""

from __future__ import annotations

import numpy as np
import pytest

from _closed_loop import load_params
from controllers.allocation import AllocationSettings, PredictiveAllocator, wrench_box

PARAMS = load_params()
B = PARAMS.B


def _in_bounds(u: np.ndarray) -> bool:
    return bool(np.all(u >= PARAMS.u_min - 1e-6) and np.all(u <= PARAMS.u_max + 1e-6))


def test_known_answer_min_norm_surge():
    alloc = PredictiveAllocator(PARAMS, AllocationSettings(wd_diag=(0, 0, 0, 0)))
    F = 12.0
    u, diag = alloc.allocate(np.array([[F, 0.0, 0.0]]), np.zeros(4))
    np.testing.assert_allclose(u[0], [F / 2, F / 2, 0.0, 0.0], atol=1e-9)
    assert not diag.failed


def test_known_answer_min_norm_general():
    # W = I, W_d = 0, no bound active: the answer is the pseudo-inverse B^+ tau
    alloc = PredictiveAllocator(PARAMS, AllocationSettings(wd_diag=(0, 0, 0, 0)))
    tau = np.array([[3.0, -2.0, 1.5], [1.0, 4.0, -0.5]])
    u, _ = alloc.allocate(tau, np.zeros(4))
    np.testing.assert_allclose(u, tau @ np.linalg.pinv(B).T, atol=1e-6)


def test_exact_wrench_when_feasible_and_bounds():
    rng = np.random.default_rng(7)
    alloc = PredictiveAllocator(PARAMS, AllocationSettings())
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
    alloc = PredictiveAllocator(PARAMS, AllocationSettings())
    tau = np.array([[39.0, 0.0, 0.0]])  # u1 + u2 = 39 with u1, u2 <= 20
    u, diag = alloc.allocate(tau, np.zeros(4))
    np.testing.assert_allclose(B @ u[0], tau[0], atol=1e-9)
    assert _in_bounds(u) and not diag.failed


def test_rate_weight_pulls_towards_previous_thrust():
    # tau = [0, 0, 0] has the null-space family u = z [1, -1, -2, 2]; W_d >> W picks z
    # close to the previous thrust's null-space component
    alloc = PredictiveAllocator(PARAMS, AllocationSettings(w_diag=(1e-3,) * 4, wd_diag=(1.0,) * 4))
    n = np.array([1.0, -1.0, -2.0, 2.0])
    u, _ = alloc.allocate(np.zeros((1, 3)), 2.0 * n)
    # analytic: z = wd n'n 2 / ((w + wd) n'n) = 2 / 1.001
    np.testing.assert_allclose(u[0], (2.0 / 1.001) * n, atol=1e-5)


def test_infeasible_is_softened_without_exception():
    alloc = PredictiveAllocator(PARAMS, AllocationSettings())
    tau = np.array([[100.0, 0.0, 0.0], [0.0, 0.0, 60.0], [5.0, 0.0, 0.0]])
    u, diag = alloc.allocate(tau, np.zeros(4))
    assert not diag.failed and "softened" in diag.status
    assert _in_bounds(u)
    np.testing.assert_allclose(u[0], [20.0, 20.0, 0.0, 0.0], atol=1e-4)  # as close as possible
    assert B[2] @ u[1] == pytest.approx(0.45 * 40 + 0.225 * 40, abs=1e-3)  # max yaw moment
    np.testing.assert_allclose(B @ u[2], tau[2], atol=1e-4)  # feasible rows still exact


def test_bad_input_falls_back():
    alloc = PredictiveAllocator(PARAMS, AllocationSettings())
    u, diag = alloc.allocate(np.array([[np.nan, 0.0, 0.0]]), np.zeros(4))
    assert diag.failed and diag.fallback == "clipped_pseudoinverse"
    assert u.shape == (1, 4) and np.all(np.isfinite(u))


def test_wrench_box_is_always_reachable():
    rng = np.random.default_rng(3)
    lo, hi = wrench_box(PARAMS, 0.3)
    corners = np.array([[sx, sy, sn] for sx in (-1, 1) for sy in (-1, 1) for sn in (-1, 1)]) * hi
    alloc = PredictiveAllocator(PARAMS, AllocationSettings())
    u, diag = alloc.allocate(np.vstack([corners, rng.uniform(lo, hi, (8, 3))]), np.zeros(4))
    assert "softened" not in diag.status
    np.testing.assert_allclose(u @ B.T, np.vstack([corners, u[8:] @ B.T]), atol=1e-9)


@pytest.mark.parametrize("field, value", [
    ("w_diag", (1.0, 1.0, 1.0)), ("wd_diag", (1.0, 1.0, 1.0, -1.0)), ("slack_weight", 0.0),
    ("eps", 0.0), ("max_iter", 0), ("polish", "yes"),
])
def test_settings_validation(field, value):
    with pytest.raises(ValueError, match=f"AllocationSettings.{field}"):
        AllocationSettings(**{field: value})
