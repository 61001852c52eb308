"""PI baseline (section 3c). The paper gives neither structure nor gains; this is the design.

Structure: a cascade, model-free (no M, C, D inside), one loop per body axis.

0. The pose it tracks. The reference rows are eta_d(k+i) at t + i ts, i = 0..2. With the
   local planner on, row 0 is the *measured* pose (eq. 9), so it carries no information:
   an error taken against it is always zero, and the velocity feed-forward taken from
   rows 0 -> 1 becomes (p_d(k+1) - p_hat) / ts, a position gain of 1 / ts = 2 1/s hidden
   in the feed-forward instead of k_pos (the defect of an earlier version: the position
   loop was bypassed in S1 and on every follower). The PI therefore reads the reference
   from rows 1 and 2, which every planner fills: the reference velocity is
       nu_ff: (eta_d(k+2) - eta_d(k+1)) / ts   (heading difference wrapped),
   and the reference pose *now* is row 1 taken back one step along it,
       eta_d*(k) = eta_d(k+1) - ts nu_ff = 2 eta_d(k+1) - eta_d(k+2).
   On a reference without eq. (9) (local planner off: the global reference) eta_d*(k) is
   row 0 up to the curvature of the path over one step (0 on a straight line at constant
   speed), so the controller behaves the same with the planner on and off
   (tests/test_pi.py::test_position_loop_with_the_planners_row_0). Hence ``horizon = 2``.
   Given only two rows (a caller with horizon 1), rows 0 and 1 are used as before.
1. Outer loop, proportional, kinematic: body-frame pose errors
       e_b = R(psi)^T (p_d*(k) - p),  e_psi = wrap(psi_d*(k) - psi)   (wrapped to (-pi, pi],
   so a heading step from 3.0 to -3.0 rad is +0.283 rad, the short way)
   give the velocity command nu_c = nu_ff + K_pos [e_b; e_psi], saturated to ``nu_max``;
   nu_ff rotated into the body frame by R(psi)^T. Without the feed-forward, a P outer loop
   lags a moving reference by v / K_pos.
2. Inner loop, PI on the body velocity error e_nu = nu_c - nu:
       tau_c = Kp e_nu + I,   I <- I + ts (Ki e_nu + (tau_a - tau_c) / T_t)
   The integral holds the thrust that balances damping and currents in steady state.
3. Allocation: ``PredictiveAllocator`` with horizon 1 (the same allocation as FL-MPC's,
   so its weights act alike). tau_c is first clipped to the wrench box the thrusters can
   always produce (``wrench_box``, same yaw fraction as FL-MPC); tau_a = B u is the wrench
   actually allocated (with the allocation's soft B u ~ tau_d, the wrench it chose).
4. Anti-windup: back-calculation with tracking time T_t (the (tau_a - tau_c) / T_t term
   bleeds the integral whenever the clip or the allocation saturates), and the integral is
   clamped to the wrench box.

The paper is silent on all of this (structure, gains, saturation, anti-windup, which
reference row): every choice above is ours and a setting.

Default gains (design model, Table I, ts = 0.5 s, thrust held). Per axis the sampled
plant is x(k+1) = phi x(k) + gamma tau(k), phi = exp(-d ts / m), gamma = (1 - phi) / d, so a
proportional gain Kp puts the closed-loop pole at phi - gamma Kp: surge (m11, Xu) Kp = 15
-> 0.28, sway (m22, Yv) Kp = 25 -> 0.36, yaw (m33, Nr) Kp = 3 -> -0.28 (stable, mildly
alternating; the limit is |pole| < 1, i.e. Kp < 5.1 in yaw). The yaw gain must be this
high because the Munk moment (m22 - m11) u v of eq. (5) (about 1 N m at u = 0.5 m/s,
v = 0.2 m/s) destabilises yaw: with Kp_r = 0.5 the heading wandered by over 1 rad on the
straight line (measured). Integral gains Ki = (4, 6, 1), i.e. integral times Kp / Ki of
about 3-4 s. Outer loop K_pos = (0.5, 0.5, 1.0) 1/s. Measured on the design model
(tests/test_pi.py): position RMSE 0.008 m on the line and 0.013 m on the 10 m circle at
0.5 m/s after 30 s.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from controllers.allocation import AllocationSettings, PredictiveAllocator
from controllers.fault_tolerance import reduced_wrench_box
from controllers.fossen import FossenParams, wrap_angle
from controllers.nmpc import check_float, check_vector
from controllers.protocol import ForcedFailure
from controllers.protocol import ControlOutput, Diagnostics, Observation


@dataclasses.dataclass(frozen=True)
class PISettings:
    """Settings of the PI baseline (cascade: P on pose, PI on body velocity)."""

    ts: float = 0.5
    """Sampling time, s (> 0)."""
    k_pos: tuple[float, float, float] = (0.5, 0.5, 1.0)
    """Outer-loop gains on body errors [x_b, y_b, psi], 1/s (each >= 0)."""
    nu_max: tuple[float, float, float] = (1.0, 0.5, 0.5)
    """Saturation of the velocity command |u|, |v|, |r|: m/s, m/s, rad/s (each > 0)."""
    kp: tuple[float, float, float] = (15.0, 25.0, 3.0)
    """Inner-loop proportional gains [X, Y, N] on [u, v, r] errors: N s/m, N s/m, N m s/rad (>= 0)."""
    ki: tuple[float, float, float] = (4.0, 6.0, 1.0)
    """Inner-loop integral gains: N/m, N/m, N m/rad (each >= 0)."""
    feedforward: bool = True
    """Use the reference velocity (eta_d(k+2) - eta_d(k+1)) / ts as velocity feed-forward
    (rows 0 -> 1 when the reference has only two rows)."""
    antiwindup_time: float = 2.0
    """Back-calculation tracking time T_t, s (> 0)."""
    yaw_fraction: float = 0.3
    """Fraction of each thruster's range kept for yaw in the wrench box (0 < f < 1)."""
    allocation: AllocationSettings = AllocationSettings()
    """Settings of the thrust allocation (horizon 1; a mapping from YAML is accepted)."""

    def __post_init__(self) -> None:
        own = "PISettings"
        check_float(own, "ts", self.ts, 0.0)
        for name, allow_zero in (("k_pos", True), ("nu_max", False), ("kp", True), ("ki", True)):
            object.__setattr__(self, name, check_vector(own, name, getattr(self, name), 3, allow_zero))
        if not isinstance(self.feedforward, bool):
            raise ValueError(f"{own}.feedforward = {self.feedforward!r}: must be true or false")
        check_float(own, "antiwindup_time", self.antiwindup_time, 0.0)
        if not (isinstance(self.yaw_fraction, (int, float)) and 0 < self.yaw_fraction < 1):
            raise ValueError(f"{own}.yaw_fraction = {self.yaw_fraction!r}: must be a number "
                             "in the open interval (0, 1)")
        if isinstance(self.allocation, dict):
            object.__setattr__(self, "allocation", AllocationSettings(**self.allocation))
        if not isinstance(self.allocation, AllocationSettings):
            raise ValueError(f"{own}.allocation = {self.allocation!r}: must be "
                             "AllocationSettings or a mapping of its fields")


class PIController:
    """PI baseline; implements ``controllers.protocol.Controller`` (horizon 1)."""

    name = "pi"
    horizon = 2
    """Reference rows 0..2: rows 1 and 2 give the tracked pose and velocity (docstring, 0.)."""

    def __init__(self, params: FossenParams, settings: PISettings | None = None) -> None:
        self.params = params
        self.settings = settings if settings is not None else PISettings()
        self.ts = self.settings.ts
        self.allocator = PredictiveAllocator(params, self.settings.allocation, self.settings.ts)
        self.allocator.prepare(1)
        self._kpos = np.asarray(self.settings.k_pos)
        self._numax = np.asarray(self.settings.nu_max)
        self._kp = np.asarray(self.settings.kp)
        self._ki = np.asarray(self.settings.ki)
        self.reset()

    def reset(self) -> None:
        """Zero the integrators and the previous thrust; the full wrench box."""
        self.thruster_status(None)
        self._integral = np.zeros(3)
        self._u_prev = np.zeros(4)
        self.allocator.reset()

    def thruster_status(self, status) -> None:
        """A thruster report (``controllers.fault_tolerance``): the wrench box that saturates
        the demand and the integrator is scaled per axis to what the working thrusters
        produce (``reduced_box_scale``); ``reset`` restores the full box."""
        self._tau_lo, self._tau_hi = reduced_wrench_box(self.params, self.settings.yaw_fraction, status)

    def inject_failure(self, active: bool) -> None:
        """Fault injection (testbed): while active, every solve fails and the documented
        fallback of this controller is used, exactly as for a real solver failure."""
        self._forced_failure = bool(active)

    def tracked_reference(self, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(eta_d*(k), reference velocity [x_dot, y_dot, psi_dot] in NED) from the reference rows:
        rows 1 and 2 when there are three or more (row 0 may be the measured pose, eq. 9),
        rows 0 and 1 when there are two (module docstring, 0.)."""
        if ref.shape[0] >= 3:
            a, b = ref[1], ref[2]
        elif ref.shape[0] == 2:
            a, b = ref[0], ref[1]
        else:
            return ref[0].copy(), np.zeros(3)
        vel = np.array([(b[0] - a[0]) / self.ts, (b[1] - a[1]) / self.ts,
                        wrap_angle(b[2] - a[2]) / self.ts])
        if ref.shape[0] >= 3:
            target = a - self.ts * vel
            target[2] = wrap_angle(target[2])
        else:
            target = a.copy()
        return target, vel

    def compute(self, obs: Observation, reference: np.ndarray) -> ControlOutput:
        t0 = time.perf_counter()
        p, s = self.params, self.settings
        try:
            if getattr(self, "_forced_failure", False):
                raise ForcedFailure("forced solver failure (fault injection)")
            ref = np.asarray(reference, dtype=float)
            if ref.ndim != 2 or ref.shape[0] < 1 or ref.shape[1] != 3:
                raise ValueError(f"reference shape {ref.shape}, expected (N + 1, 3)")
            eta = np.asarray(obs.eta, dtype=float)
            nu = np.asarray(obs.nu, dtype=float)
            if not (np.all(np.isfinite(eta)) and np.all(np.isfinite(nu)) and np.all(np.isfinite(ref))):
                raise ValueError("non-finite observation or reference")
            c, sn = math.cos(eta[2]), math.sin(eta[2])
            target, vel = self.tracked_reference(ref)
            dp = target[:2] - eta[:2]
            e = np.array([c * dp[0] + sn * dp[1], -sn * dp[0] + c * dp[1],
                          wrap_angle(target[2] - eta[2])])
            nu_c = self._kpos * e
            if s.feedforward:
                nu_c += np.array([c * vel[0] + sn * vel[1], -sn * vel[0] + c * vel[1], vel[2]])
            nu_c = np.clip(nu_c, -self._numax, self._numax)
            e_nu = nu_c - nu
            tau_c = self._kp * e_nu + self._integral
            tau_cl = np.clip(tau_c, self._tau_lo, self._tau_hi)
            U, adiag = self.allocator.allocate(tau_cl[None, :], self._u_prev)
            u = np.clip(U[0], p.u_min, p.u_max)
            tau_a = p.B @ u
            self._integral += self.ts * (self._ki * e_nu + (tau_a - tau_c) / s.antiwindup_time)
            self._integral = np.clip(self._integral, self._tau_lo, self._tau_hi)
            self._u_prev = u
            diag = Diagnostics(solve_time_s=time.perf_counter() - t0, iterations=adiag.iterations,
                               status=f"allocation: {adiag.status}", fallback=adiag.fallback,
                               failed=adiag.failed)
            return ControlOutput(u=u, diagnostics=diag, predicted_eta=None)
        except Exception as exc:  # never raise to the caller
            u = np.zeros(4)
            self._u_prev = u
            return ControlOutput(u=u, diagnostics=Diagnostics(
                solve_time_s=time.perf_counter() - t0, status=f"exception: {exc}",
                fallback="zero_thrust", failed=True))
