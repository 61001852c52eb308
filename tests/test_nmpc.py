"""NMPC (eq. 17-23) in closed loop on the design model (RK4, 10 substeps per 0.5 s, thrust held).

Measured position RMSE after the 30 s transient (start 1 m east of the path, at rest):
straight line 0.0004 m, 10 m circle 0.0005 m. NMPC has the exact design model, so the
residual is only the solver tolerance and the 1-substep RK4 prediction vs the 10-substep
simulation; the tolerances below (0.01 m) are 20x the measured value, far below the
paper's field RMSE (~1 m), and still catch any model, wrap or warm-start regression
(those gave decimetres in development).
"""

from __future__ import annotations

import numpy as np
import pytest

from _closed_loop import (circle, hold_pose, load_params, reference, simulate, start_on,
                          straight_line)
from controllers.fossen import wrap_angle
from controllers.nmpc import NMPC, NMPCSettings, unwrap_heading_reference
from controllers.protocol import Controller, Observation

PARAMS = load_params()
BOUND_TOL = 1e-6


@pytest.fixture(scope="module")
def nmpc() -> NMPC:
    return NMPC(PARAMS, NMPCSettings())


def _within_bounds(u: np.ndarray) -> bool:
    return bool(np.all(u >= PARAMS.u_min - BOUND_TOL) and np.all(u <= PARAMS.u_max + BOUND_TOL))


def test_protocol_and_defaults(nmpc):
    assert isinstance(nmpc, Controller)
    assert nmpc.name == "nmpc" and nmpc.horizon == 10 and nmpc.ts == 0.5
    x = start_on(straight_line)
    out = nmpc.compute(Observation(0.0, x[:3], x[3:]), reference(straight_line, 0.0, 10, 0.5))
    assert out.predicted_eta.shape == (11, 3)
    assert out.u.shape == (4,) and not out.diagnostics.failed
    assert out.diagnostics.iterations >= 1 and out.diagnostics.solve_time_s > 0


def test_straight_line(nmpc):
    run = simulate(nmpc, PARAMS, straight_line, 120, start_on(straight_line, 1.0))
    assert _within_bounds(run.u)
    assert not run.failed.any()
    assert run.position_rmse(30.0) < 0.01  # measured 0.0004 m


def test_circle(nmpc):
    run = simulate(nmpc, PARAMS, circle, 300, start_on(circle, 1.0))
    assert _within_bounds(run.u)
    assert not run.failed.any()
    assert run.position_rmse(30.0) < 0.01  # measured 0.0005 m
    assert run.heading_rmse(30.0) < 0.01  # measured 0.0001 rad


def test_heading_step_short_way(nmpc):
    # 3.0 -> -3.0 rad: the short way is +0.283 rad through pi, the long way -5.98 rad
    run = simulate(nmpc, PARAMS, hold_pose(-3.0), 60, np.array([0, 0, 3.0, 0, 0, 0]))
    target = 3.0 + wrap_angle(-3.0 - 3.0)
    assert _within_bounds(run.u)
    assert run.psi_unwrapped.min() > 3.0 - 0.05  # never turned the other way (measured 3.000)
    assert run.psi_unwrapped.max() < target + 0.5  # overshoot measured 0.023 rad
    assert abs(wrap_angle(run.eta[-1, 2] + 3.0)) < 1e-3
    assert np.abs(run.eta[:, :2]).max() < 0.05  # stays on the spot


def test_saturating_start_respects_bounds(nmpc):
    # 8 m off the line, heading 1.5 rad off: thrust saturates, the plan must stay in bounds
    run = simulate(nmpc, PARAMS, straight_line, 160, np.array([0, 8, 1.5, 0, 0, 0]))
    assert _within_bounds(run.u)
    assert np.abs(run.u).max() > PARAMS.thrust_max - 1e-3  # the bound was active
    assert run.position_rmse(60.0) < 0.01  # measured 0.0004 m (6 of 160 solves fall back)


def test_unwrap_heading_reference():
    out = unwrap_heading_reference(3.0, np.array([-3.0, -2.9, 3.1, -3.1]))
    np.testing.assert_allclose(out, [2 * np.pi - 3.0, 2 * np.pi - 2.9, 3.1, 2 * np.pi - 3.1],
                               atol=1e-12)


def test_fallbacks_never_raise():
    ctrl = NMPC(PARAMS, NMPCSettings())
    x = start_on(straight_line)
    bad = np.full((11, 3), np.nan)
    out = ctrl.compute(Observation(0.0, x[:3], x[3:]), bad)
    assert out.diagnostics.failed and out.diagnostics.fallback == "zero_thrust"
    np.testing.assert_array_equal(out.u, np.zeros(4))
    good = ctrl.compute(Observation(0.0, x[:3], x[3:]), reference(straight_line, 0.0, 10, 0.5))
    assert not good.diagnostics.failed
    out = ctrl.compute(Observation(0.5, x[:3], x[3:]), bad[:5])  # wrong shape
    assert out.diagnostics.failed and out.diagnostics.fallback == "shifted_previous"
    plan_next = ctrl._plan_u[1]
    np.testing.assert_allclose(out.u, np.clip(plan_next, PARAMS.u_min, PARAMS.u_max))


@pytest.mark.parametrize("field, value", [
    ("horizon", 0), ("ts", 0.0), ("q_diag", (1.0, -1.0, 1.0)), ("r_diag", (1.0, 1.0, 1.0)),
    ("solver", "snopt"), ("max_iter", 0), ("tol", -1.0), ("terminal_weight", -1.0),
])
def test_settings_validation(field, value):
    with pytest.raises(ValueError, match=f"NMPCSettings.{field}"):
        NMPCSettings(**{field: value})


def test_settings_from_yaml_lists():
    s = NMPCSettings(q_diag=[2, 2, 1], r_diag=[0.01, 0.01, 0.01, 0.01])
    assert s.q_diag == (2.0, 2.0, 1.0) and len(s.r_diag) == 4


def test_gn_sqp_reaches_the_ipopt_optimum():
    """gn_sqp (single shooting, Gauss-Newton, DAQP) solves the same problem as the
    multiple-shooting NLP: on random states near a circle it lands on ipopt's optimum.
    Measured (8 seeds): tight tolerance |du0| <= 3e-8 N, plans 3e-9 m apart; the default
    tolerance (1e-2 N on the step) |du0| <= 6.2e-4 N."""
    from _closed_loop import circle

    rng = np.random.default_rng(1)
    ip = NMPC(PARAMS, NMPCSettings(solver="ipopt", tol=1e-9))
    tight = NMPC(PARAMS, NMPCSettings(tol=1e-7, max_iter=300))
    default = NMPC(PARAMS, NMPCSettings())
    for _ in range(6):
        t = rng.uniform(0, 100)
        ref = reference(circle, t, 10, 0.5)
        x = np.concatenate([ref[0] + rng.normal(0, [0.5, 0.5, 0.3]),
                            rng.normal(0, [0.2, 0.1, 0.1]) + [0.5, 0.0, 0.05]])
        obs = Observation(t, x[:3], x[3:])
        outs = []
        for c in (ip, tight, default):
            c.reset()
            outs.append(c.compute(obs, ref))
        assert not any(o.diagnostics.failed for o in outs)
        assert outs[1].diagnostics.status == "converged"
        np.testing.assert_allclose(outs[1].u, outs[0].u, atol=1e-5)
        np.testing.assert_allclose(outs[1].predicted_eta, outs[0].predicted_eta, atol=1e-6)
        np.testing.assert_allclose(outs[2].u, outs[0].u, atol=5e-3)


def test_gn_sqp_settings_defaults_per_solver():
    gn, ip = NMPCSettings(), NMPCSettings(solver="ipopt")
    assert gn.solver == "gn_sqp" and gn.max_iter == 30 and gn.tol == 1e-2
    assert ip.max_iter == 200 and ip.tol == 1e-6
    assert NMPCSettings(max_iter=5).max_iter == 5


def test_extreme_state_never_raises_and_respects_bounds():
    """A measured state far outside the prediction's valid range (50 rad/s yaw, 5 m/s
    sway): the 1-substep RK4 rollout diverges; the NMPC must return bounded thrust."""
    ctrl = NMPC(PARAMS, NMPCSettings())
    x = np.array([0.0, 0.0, 0.0, 3.0, 5.0, 50.0])
    out = ctrl.compute(Observation(0.0, x[:3], x[3:]), reference(straight_line, 0.0, 10, 0.5))
    assert out.u.shape == (4,) and np.all(np.isfinite(out.u)) and _within_bounds(out.u)
    ok = start_on(straight_line)
    out = ctrl.compute(Observation(0.5, ok[:3], ok[3:]), reference(straight_line, 0.5, 10, 0.5))
    assert not out.diagnostics.failed  # and recovers on the next sane state
