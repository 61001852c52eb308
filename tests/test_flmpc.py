"""FL-MPC (eq. 24-31) + predictive allocation in closed loop on the design model
(RK4, 10 substeps per 0.5 s, thrust held).

Measured position RMSE after the 30 s transient (start 1 m east of the path, at rest):
straight line 2e-5 m, 10 m circle 0.0041 m (the circle's residual comes from C(nu) and D
being linearised at nu_hat over the step while the vessel turns). Tolerances: 0.01 m on
the line and 0.02 m on the circle, ~5x the measured value, so a regression (e.g. a wrong
sign in (26), dropping the wrap, or the chattering the zeta regulariser removes, which gave
0.05-0.09 m) fails.
"""

from __future__ import annotations

import numpy as np
import pytest

from _closed_loop import (circle, hold_pose, load_params, reference, simulate, start_on,
                          straight_line)
from controllers.allocation import wrench_box
from controllers.fossen import wrap_angle
from controllers.flmpc import FLMPC, FLMPCSettings
from controllers.protocol import Controller, Observation

PARAMS = load_params()
BOUND_TOL = 1e-6


@pytest.fixture(scope="module")
def flmpc() -> FLMPC:
    return FLMPC(PARAMS, FLMPCSettings())


def _within_bounds(u: np.ndarray) -> bool:
    return bool(np.all(u >= PARAMS.u_min - BOUND_TOL) and np.all(u <= PARAMS.u_max + BOUND_TOL))


def test_protocol_and_defaults(flmpc):
    assert isinstance(flmpc, Controller)
    assert flmpc.name == "flmpc" and flmpc.horizon == 20 and flmpc.ts == 0.5
    x = start_on(straight_line)
    out = flmpc.compute(Observation(0.0, x[:3], x[3:]), reference(straight_line, 0.0, 20, 0.5))
    assert out.predicted_eta.shape == (21, 3) and out.u.shape == (4,)
    assert not out.diagnostics.failed and out.diagnostics.solve_time_s > 0


def test_exact_discretisation(flmpc):
    a = np.asarray(FLMPCSettings().a_diag)
    np.testing.assert_allclose(np.diag(flmpc._Ad), np.exp(-a * 0.5), rtol=1e-12)
    np.testing.assert_allclose(np.diag(flmpc._Bd), (1 - np.exp(-a * 0.5)) / a, rtol=1e-12)


def test_velocity_reference_eq_26_27(flmpc):
    # on the line, at rest at the start, heading north: nubar_d(i) = 0.5 m/s surge for all i
    ref = reference(straight_line, 0.0, 20, 0.5)
    nu_d = flmpc.velocity_reference(np.zeros(3), np.zeros(3), ref)
    np.testing.assert_allclose(nu_d, np.tile([1.0, 0.0, 0.0], (20, 1)), atol=1e-12)
    # yaw wrapped: from 3.0 to -3.0 the yaw demand is positive (+0.283 rad, the short way)
    nu_d = flmpc.velocity_reference(np.array([0, 0, 3.0]), np.zeros(3), np.tile([0, 0, -3.0], (21, 1)))
    assert np.all(nu_d[:, 2] > 0)
    np.testing.assert_allclose(nu_d[0, 2], 2 * (2 * np.pi - 6.0) / 0.5, rtol=1e-12)


def test_velocity_reference_correction_variant():
    """'correction': beta scales only the correction, not the reference's own motion."""
    beta = 4.0
    ctrl = FLMPC(PARAMS, FLMPCSettings(beta=beta, velocity_reference="correction"))
    paper = FLMPC(PARAMS, FLMPCSettings(beta=beta))
    ref = reference(straight_line, 0.0, 20, 0.5)
    # on the reference, moving with it: nu_d = the reference velocity, for every beta
    on = ctrl.velocity_reference(np.zeros(3), np.array([0.5, 0, 0]), ref)
    np.testing.assert_allclose(on, np.tile([0.5, 0.0, 0.0], (20, 1)), atol=1e-12)
    # eq. (26) as written slows the reference's own motion by beta
    np.testing.assert_allclose(paper.velocity_reference(np.zeros(3), np.array([0.5, 0, 0]), ref)[:, 0],
                               2 * (0.5 / beta - 0.5) + 0.5, atol=1e-12)
    # 1 m to port of the line (y = -1), at rest on it: the correction is the error / (beta i ts)
    nu_d = ctrl.velocity_reference(np.array([0.0, -1.0, 0.0]), np.array([0.5, 0, 0]), ref)
    i = np.arange(1, 21)
    np.testing.assert_allclose(nu_d[:, 1], 2 * (1.0 / (beta * i * 0.5)), atol=1e-12)
    # row 0 pinned to the measured pose (eq. 9) changes nothing: rows 1, 2 define "now"
    pinned = ref.copy()
    pinned[0, :2] = [0.0, -1.0]
    np.testing.assert_allclose(ctrl.velocity_reference(np.array([0.0, -1.0, 0.0]), np.array([0.5, 0, 0]), pinned),
                               nu_d, atol=1e-12)


@pytest.mark.parametrize("path, steps, tol", [(straight_line, 200, 0.02), (circle, 300, 0.15)])
def test_correction_variant_tracks_where_the_paper_form_lags(path, steps, tol):
    """beta = 4, A = -0.25 I, row 0 pinned to the measured pose (eq. 9), start 1 m off.
    Measured position RMSE after 60 s: 'correction' 0.0048 m (line) / 0.055 m (circle);
    'paper' (eq. 26 as written, beta also slows the reference's motion) 1.06 / 1.05 m."""
    rmse = {}
    for form in ("correction", "paper"):
        ctrl = FLMPC(PARAMS, FLMPCSettings(beta=4.0, a_diag=(0.25, 0.25, 0.25), velocity_reference=form))
        run = simulate(ctrl, PARAMS, path, steps, start_on(path, 1.0), pin_row0=True)
        assert _within_bounds(run.u) and not run.failed.any()
        rmse[form] = run.position_rmse(60.0)
    assert rmse["correction"] < tol
    assert rmse["paper"] > 0.5


def test_straight_line(flmpc):
    run = simulate(flmpc, PARAMS, straight_line, 120, start_on(straight_line, 1.0))
    assert _within_bounds(run.u) and not run.failed.any()
    assert run.position_rmse(30.0) < 0.01  # measured 2e-5 m


def test_circle(flmpc):
    run = simulate(flmpc, PARAMS, circle, 300, start_on(circle, 1.0))
    assert _within_bounds(run.u) and not run.failed.any()
    assert run.position_rmse(30.0) < 0.02  # measured 0.0041 m
    assert run.heading_rmse(30.0) < 0.02  # measured 3e-5 rad


def test_heading_step_short_way(flmpc):
    run = simulate(flmpc, PARAMS, hold_pose(-3.0), 60, np.array([0, 0, 3.0, 0, 0, 0]))
    target = 3.0 + wrap_angle(-3.0 - 3.0)
    assert _within_bounds(run.u)
    assert run.psi_unwrapped.min() > 3.0 - 0.05  # measured 3.000
    assert run.psi_unwrapped.max() < target + 0.5  # overshoot measured 0.072 rad
    assert abs(wrap_angle(run.eta[-1, 2] + 3.0)) < 1e-3


def test_saturating_start_respects_bounds(flmpc):
    run = simulate(flmpc, PARAMS, straight_line, 160, np.array([0, 8, 1.5, 0, 0, 0]))
    assert _within_bounds(run.u) and not run.failed.any()
    assert np.abs(run.u).max() > PARAMS.thrust_max - 1e-3  # the bound was active
    assert run.position_rmse(60.0) < 0.01  # measured 4e-8 m


def test_planned_wrenches_inside_box(flmpc):
    x = np.array([0, 8, 1.5, 0, 0, 0])
    flmpc.reset()
    flmpc.compute(Observation(0.0, x[:3], x[3:]), reference(straight_line, 0.0, 20, 0.5))
    lo, hi = wrench_box(PARAMS, FLMPCSettings().yaw_fraction)
    np.testing.assert_allclose(hi, [28.0, 28.0, 8.1], rtol=1e-12)  # 2 (1 - f) U, f (a + b) U
    tau = flmpc._Ac @ flmpc._zeta  # rows of (30); at rest the nu_hat offsets are zero
    assert tau.shape == (60,)
    assert np.all(tau >= np.tile(lo, 20) - 1e-3) and np.all(tau <= np.tile(hi, 20) + 1e-3)
    assert np.abs(tau).max() > 0.99 * hi.min()  # far off the path the box is active


def test_paper_constraint_form_runs():
    ctrl = FLMPC(PARAMS, FLMPCSettings(constraint_form="paper"))
    run = simulate(ctrl, PARAMS, straight_line, 60, start_on(straight_line, 1.0))
    assert _within_bounds(run.u) and not run.failed.any()


def test_fallbacks_never_raise():
    ctrl = FLMPC(PARAMS, FLMPCSettings())
    x = start_on(straight_line)
    out = ctrl.compute(Observation(0.0, x[:3], x[3:]), np.full((21, 3), np.nan))
    assert out.diagnostics.failed and out.diagnostics.fallback == "zero_thrust"
    ctrl.compute(Observation(0.0, x[:3], x[3:]), reference(straight_line, 0.0, 20, 0.5))
    out = ctrl.compute(Observation(0.5, x[:3], x[3:]), np.zeros((3, 3)))
    assert out.diagnostics.failed and out.diagnostics.fallback == "shifted_previous"
    assert _within_bounds(out.u)


@pytest.mark.parametrize("field, value", [
    ("horizon", 0), ("ts", -0.5), ("a_diag", (1.0, 0.0, 1.0)), ("b_diag", (1.0, 1.0)),
    ("beta", 0.0), ("q_diag", (1.0, 1.0, -1.0)), ("zeta_weight", 0.0), ("yaw_fraction", 1.0),
    ("constraint_form", "discrete"), ("eps", 0.0), ("max_iter", 0), ("allocation", 3),
    ("velocity_reference", "both"),
])
def test_settings_validation(field, value):
    with pytest.raises(ValueError, match=f"FLMPCSettings.{field}"):
        FLMPCSettings(**{field: value})


def test_settings_from_yaml_mapping():
    s = FLMPCSettings(q_diag=[1, 1, 2], allocation={"wd_diag": [0.5, 0.5, 0.5, 0.5]})
    assert s.q_diag == (1.0, 1.0, 2.0) and s.allocation.wd_diag == (0.5, 0.5, 0.5, 0.5)
