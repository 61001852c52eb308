"""PI baseline in closed loop on the design model (RK4, 10 substeps per 0.5 s, thrust held).

Measured position RMSE after the 30 s transient (start 1 m east of the path, at rest):
straight line 0.0082 m, 10 m circle 0.0129 m (heading RMSE 0.024 / 0.012 rad). The
residual is the lag of a model-free loop whose integrators have to build up the thrust
that balances damping (and, on the circle, the turn). Tolerances: 0.03 m (line) and
0.04 m (circle), ~3x the measured value; the weak-yaw-gain design the module docstring
warns about gave 0.4-1.8 m and fails them.
"""

from __future__ import annotations

import numpy as np
import pytest

from _closed_loop import (circle, hold_pose, load_params, reference, simulate, start_on,
                          straight_line)
from controllers.fossen import wrap_angle
from controllers.pi import PIController, PISettings
from controllers.protocol import Controller, Observation

PARAMS = load_params()
BOUND_TOL = 1e-6


@pytest.fixture(scope="module")
def pi() -> PIController:
    return PIController(PARAMS, PISettings())


def _within_bounds(u: np.ndarray) -> bool:
    return bool(np.all(u >= PARAMS.u_min - BOUND_TOL) and np.all(u <= PARAMS.u_max + BOUND_TOL))


def test_protocol(pi):
    assert isinstance(pi, Controller)
    assert pi.name == "pi" and pi.horizon == 2 and pi.ts == 0.5
    x = start_on(straight_line)
    out = pi.compute(Observation(0.0, x[:3], x[3:]), reference(straight_line, 0.0, 1, 0.5))
    assert out.u.shape == (4,) and not out.diagnostics.failed


def test_straight_line(pi):
    run = simulate(pi, PARAMS, straight_line, 120, start_on(straight_line, 1.0))
    assert _within_bounds(run.u) and not run.failed.any()
    assert run.position_rmse(30.0) < 0.03  # measured 0.0082 m


def test_circle(pi):
    run = simulate(pi, PARAMS, circle, 300, start_on(circle, 1.0))
    assert _within_bounds(run.u) and not run.failed.any()
    assert run.position_rmse(30.0) < 0.04  # measured 0.0129 m
    assert run.heading_rmse(30.0) < 0.04  # measured 0.0116 rad


def test_heading_step_short_way(pi):
    run = simulate(pi, PARAMS, hold_pose(-3.0), 60, np.array([0, 0, 3.0, 0, 0, 0]))
    target = 3.0 + wrap_angle(-3.0 - 3.0)
    assert _within_bounds(run.u)
    assert run.psi_unwrapped.min() > 3.0 - 0.05  # measured 3.000
    assert run.psi_unwrapped.max() < target + 0.5  # overshoot measured 0.007 rad
    assert abs(wrap_angle(run.eta[-1, 2] + 3.0)) < 1e-3


def test_saturating_start_respects_bounds():
    # gains high enough that the wrench command hits the box, exercising anti-windup (the
    # exact allocation, so that the allocated wrench shows the box)
    ctrl = PIController(PARAMS, PISettings(kp=(40.0, 60.0, 4.0), nu_max=(2.0, 1.0, 1.0),
                                            allocation={"mode": "exact"}))
    run = simulate(ctrl, PARAMS, straight_line, 160, np.array([0, 8, 1.5, 0, 0, 0]))
    assert _within_bounds(run.u) and not run.failed.any()
    tau = run.u @ PARAMS.B.T
    assert (np.abs(tau) / ctrl._tau_hi).max() > 0.999  # the wrench box was active
    assert run.position_rmse(60.0) < 0.05


def test_antiwindup_bounds_integral():
    ctrl = PIController(PARAMS, PISettings())
    x = np.zeros(6)
    far = np.tile([1000.0, 0.0, 0.0], (2, 1))  # unreachable: command saturates for ever
    for k in range(200):
        ctrl.compute(Observation(0.5 * k, x[:3], x[3:]), far)
    lo, hi = ctrl._tau_lo, ctrl._tau_hi
    assert np.all(ctrl._integral <= hi + 1e-9) and np.all(ctrl._integral >= lo - 1e-9)


def test_never_raises():
    ctrl = PIController(PARAMS, PISettings())
    out = ctrl.compute(Observation(0.0, np.zeros(3), np.zeros(3)), np.full((2, 3), np.nan))
    assert out.diagnostics.failed and out.diagnostics.fallback == "zero_thrust"
    np.testing.assert_array_equal(out.u, np.zeros(4))


@pytest.mark.parametrize("field, value", [
    ("ts", 0.0), ("k_pos", (1.0, -1.0, 1.0)), ("nu_max", (1.0, 0.0, 1.0)), ("kp", (1.0, 1.0)),
    ("ki", "abc"), ("feedforward", 1), ("antiwindup_time", 0.0), ("yaw_fraction", 0.0),
    ("allocation", [1, 2]),
])
def test_settings_validation(field, value):
    with pytest.raises(ValueError, match=f"PISettings.{field}"):
        PISettings(**{field: value})


@pytest.mark.parametrize("path, steps", [(straight_line, 120), (circle, 160)])
def test_position_loop_with_the_planners_row_0(path, steps):
    """With the local planner on, row 0 of the reference is the measured position (eq. 9).
    The position loop must still act with K_pos: the closed loop on such references is the
    one on the plain path reference. The earlier PI took its error against row 0 (always
    zero there) and its feed-forward from rows 0 -> 1, (p_d(k+1) - p_hat) / ts, a hidden
    position gain of 1 / ts = 2 1/s (sway saturated at nu_max): from 1 m off the line its
    track differed from the plain-reference one by 0.18 m and overshot the line by 0.11 m
    (measured); now the two tracks agree to 0.0 m on the line."""
    ctrl = PIController(PARAMS, PISettings())
    x0 = start_on(path, 1.0)
    plain = simulate(ctrl, PARAMS, path, steps, x0)
    pinned = simulate(ctrl, PARAMS, path, steps, x0, pin_row0=True)
    assert np.max(np.linalg.norm(pinned.eta[:, :2] - plain.eta[:, :2], axis=1)) < 0.02
    assert pinned.position_rmse(30.0) < 0.04
