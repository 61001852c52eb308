"""Navigation filter of one vessel: an extended Kalman filter on the design model.

The filter gives each agent its own state estimate (eta_hat, nu_hat) from GNSS position,
compass heading and gyro yaw rate, predicting with the 3-DOF Fossen model of eq. (1)-(7),
(22) (``controllers.fossen``) and the thrust that was actually applied. It is part of the
vessel's GNC and therefore pure numpy/scipy: no MuJoCo, no plant, no testbed.

State (NED, SI): x = [x, y, psi, u, v, r] (6), optionally augmented, in this order, by
  * d  = [dX, dY, dN]    thrust-independent body-frame disturbance (N, N, N m), random walk;
  * bg = gyro bias       (rad/s), random walk;
  * bp = [bx, by]        GNSS position bias (m), first-order Gauss-Markov (random walk if
                         the correlation time is infinite).

Process model: x_dot = f(x, tau = B u_thr, d) (eq. 22) plus continuous white noise on the
accelerations [u_dot, v_dot, r_dot] (unmodelled forces: waves, wind gusts, thrust error)
and a small white noise on the kinematics [x_dot, y_dot, psi_dot] (model error of eq. 2).
The mean is propagated by RK4 (``controllers.fossen.rk4_step``'s arithmetic; thrust held);
the covariance with the Jacobian F of f at the start of the step: Phi = expm(F dt) by its
third-order series, Qd = int Phi Qc Phi' by the trapezoid rule (dt <= max_predict_dt).
The arithmetic of a prediction sub-step and of an update is compiled
(``controllers.navigation_kernels``); this module keeps the bookkeeping.

Measurements (``Measurement``): ``gnss`` position [x, y] (m), ``heading`` psi (rad; the
innovation is wrapped to (-pi, pi]), ``gyro`` yaw rate r (rad/s). Each has a stamp = its
time of validity.

Latency (decision): the filter keeps a short history (``EKFSettings.history_s``) of its
operations with the state before each one. A measurement whose stamp lies before the
filter's current time (the GNSS fix that arrives ``latency`` s late) rolls the filter back
to the stamp, is fused there, and the stored predictions and later measurements are
replayed: the exact out-of-sequence update, at the cost of re-propagating ``latency`` s.
Measurements older than the history are dropped and counted (``stats["too_old"]``).

Missing measurements (dropout) need nothing special: the filter only predicts and the
covariance grows with the process noise.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Iterable, Literal, Sequence

import numpy as np
from controllers import navigation_kernels as _kernels
from controllers.fossen import FossenParams, wrap_angle
from controllers.protocol import Measurement, MeasurementKind  # noqa: F401  (re-exported)

_EPS_T = 1e-9  # s, tolerance when comparing time stamps


def _check(cond: bool, name: str, val, allowed: str) -> None:
    if not cond:
        raise ValueError(f"EKFSettings.{name} = {val!r}: must be {allowed}")


def _pos3(name: str, val) -> tuple[float, float, float]:
    t = tuple(float(v) for v in val)
    _check(len(t) == 3 and all(math.isfinite(v) and v >= 0 for v in t), name, val,
           "three finite numbers >= 0")
    return t  # type: ignore[return-value]


@dataclasses.dataclass(frozen=True)
class EKFSettings:
    """Tuning of the navigation EKF. Noise figures are standard deviations (densities for
    continuous processes); the filter squares them."""

    accel_noise: tuple[float, float, float] = (0.03, 0.03, 0.05)
    """Process noise densities on [u_dot, v_dot, r_dot]: m/s^2/sqrt(Hz), m/s^2/sqrt(Hz),
    rad/s^2/sqrt(Hz) (each >= 0). Unmodelled forces of ~0.4 N/sqrt(Hz) on the 13 kg hull
    (surge) and ~0.06 N m/sqrt(Hz) on the 1.27 kg m^2 yaw inertia; the NEES test in
    tests/test_sensors_nav.py checks consistency against a plant with such force noise."""
    kinematic_noise: tuple[float, float, float] = (1e-3, 1e-3, 1e-4)
    """Process noise densities on [x_dot, y_dot, psi_dot]: m/s/sqrt(Hz), m/s/sqrt(Hz),
    rad/s/sqrt(Hz) (each >= 0); keeps P positive definite, covers small eq. (2) errors."""
    estimate_disturbance: bool = False
    """Augment the state with a body-frame disturbance d = [dX, dY, dN] (eq. 1)."""
    disturbance_rw: tuple[float, float, float] = (0.05, 0.05, 0.01)
    """Random-walk densities of d: N/sqrt(s), N/sqrt(s), N m/sqrt(s) (each >= 0); wind and
    current forces on the 1:4 Roboat change over tens of seconds (~0.3 N in 30 s)."""
    disturbance_sigma0: tuple[float, float, float] = (1.0, 1.0, 0.2)
    """Initial std of d when ``reset`` is given no covariance for it: N, N, N m (each >= 0)."""
    estimate_gyro_bias: bool = True
    """Augment the state with the gyro bias bg (rad/s)."""
    gyro_bias_rw: float = 1e-5
    """Random-walk density of bg, rad/s/sqrt(s) (>= 0): MEMS rate random walk, e.g. the
    testbed.world.sensors gyro default (Bosch BMI088-class)."""
    gyro_bias_sigma0: float = 2e-3
    """Initial std of bg, rad/s (>= 0): MEMS turn-on bias ~0.1 deg/s."""
    estimate_gnss_bias: bool = True
    """Augment the state with a GNSS position bias bp = [bx, by] (m)."""
    gnss_bias_rw: float = 9.1e-4
    """Driving noise density of bp, m/sqrt(s) (>= 0); the RTK preset of testbed.world.sensors."""
    gnss_bias_tau: float = 60.0
    """Correlation time of bp, s (> 0; math.inf for a pure random walk)."""
    gnss_sigma: float = 0.01
    """Default GNSS noise std per axis, m (> 0), used when a reading carries no R
    (u-blox ZED-F9P RTK fixed: 0.01 m + 1 ppm CEP)."""
    heading_sigma: float = 0.0175
    """Default heading noise std, rad (> 0): 1 deg, a calibrated MEMS compass."""
    gyro_sigma: float = 1.2e-3
    """Default gyro noise std per sample, rad/s (> 0): 1.75e-4 rad/s/sqrt(Hz) at 50 Hz."""
    history_s: float = 1.0
    """Length of the operation history kept for delayed measurements, s (>= 0); must
    exceed the largest sensor latency."""
    max_predict_dt: float = 0.05
    """Longest single prediction step, s (> 0); longer intervals are split (RK4 accuracy
    and the first-order Jacobian: the model's fastest time constant is m33/Nr = 1.65 s)."""
    thrust_time_constant: float = 0.0
    """First-order lag of the thrusters the filter predicts with, s (>= 0; 0: the thrust
    acts as commanded, the design model's assumption). The prediction then uses, over each
    sub-step, the mean of the commanded thrust passed through this lag (and
    ``thrust_rate_limit``): the vessel's own actuator data sheet, not the plant's state."""
    thrust_rate_limit: float = math.inf
    """Largest thrust slew rate the filter's thruster lag allows, N/s (> 0; inf = none)."""
    gate_chi2: float = math.inf
    """Innovation gate: a reading with normalised innovation squared above this is
    rejected (> 0; inf = no gate; 13.8 is the 99.9 % point for 2 DOF)."""

    def __post_init__(self) -> None:
        for name in ("accel_noise", "kinematic_noise", "disturbance_rw", "disturbance_sigma0"):
            object.__setattr__(self, name, _pos3(name, getattr(self, name)))
        for name in ("gyro_bias_rw", "gyro_bias_sigma0", "gnss_bias_rw", "history_s"):
            v = getattr(self, name)
            _check(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0, name, v, "a finite number >= 0")
        for name in ("gnss_sigma", "heading_sigma", "gyro_sigma", "max_predict_dt"):
            v = getattr(self, name)
            _check(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, name, v, "a finite number > 0")
        _check(isinstance(self.gnss_bias_tau, (int, float)) and self.gnss_bias_tau > 0,
               "gnss_bias_tau", self.gnss_bias_tau, "> 0 (math.inf allowed)")
        _check(isinstance(self.thrust_time_constant, (int, float)) and math.isfinite(self.thrust_time_constant)
               and self.thrust_time_constant >= 0, "thrust_time_constant", self.thrust_time_constant,
               "a finite number >= 0")
        _check(isinstance(self.thrust_rate_limit, (int, float)) and self.thrust_rate_limit > 0,
               "thrust_rate_limit", self.thrust_rate_limit, "> 0 (math.inf allowed)")
        _check(isinstance(self.gate_chi2, (int, float)) and self.gate_chi2 > 0,
               "gate_chi2", self.gate_chi2, "> 0 (math.inf allowed)")


@dataclasses.dataclass
class _Op:
    """One step of the filter's history: the state before it and what was done."""

    t: float
    x: np.ndarray
    P: np.ndarray
    kind: str  # "predict" or "update"
    u: np.ndarray | None = None  # predict: thrust held, N
    dt: float = 0.0  # predict: duration, s
    meas: Measurement | None = None  # update


class EKF:
    """Extended Kalman filter on the design model; see the module docstring.

    Typical use once per navigation period::

        ekf = EKF(params, EKFSettings()); ekf.reset(x0, P0, t0=0.0)
        eta, nu, P = ekf.step(t, measurements, u_applied)   # u_applied held since last call
    """

    def __init__(self, params: FossenParams, settings: EKFSettings | None = None) -> None:
        self.params = params
        self.settings = settings or EKFSettings()
        s = self.settings
        n = 6
        self.i_d = self.i_bg = self.i_bp = None
        if s.estimate_disturbance:
            self.i_d, n = slice(n, n + 3), n + 3
        if s.estimate_gyro_bias:
            self.i_bg, n = n, n + 1
        if s.estimate_gnss_bias:
            self.i_bp, n = slice(n, n + 2), n + 2
        self.n = n
        qc = np.zeros(n)
        qc[0:3] = np.square(s.kinematic_noise)
        qc[3:6] = np.square(s.accel_noise)
        if self.i_d is not None:
            qc[self.i_d] = np.square(s.disturbance_rw)
        if self.i_bg is not None:
            qc[self.i_bg] = s.gyro_bias_rw ** 2
        if self.i_bp is not None:
            qc[self.i_bp] = s.gnss_bias_rw ** 2
        self._qc = qc
        # the compiled kernels' arguments (controllers.navigation_kernels)
        self._prm = np.array([params.m11, params.m22, params.m33, params.Xu, params.Yv, params.Nr])
        self._Bm = np.array(params.B)   # a writable copy: one numba signature
        self._k_d = -1 if self.i_d is None else self.i_d.start
        self._k_bp = -1 if self.i_bp is None else self.i_bp.start
        _kernels.warm_up()
        self.stats = {"gnss": 0, "heading": 0, "gyro": 0, "rejected": 0, "too_old": 0, "replayed": 0}
        self.last_innovation: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        """Per kind: (innovation, its covariance S) of the latest fused reading."""
        self.reset(np.zeros(6))

    # --- state ------------------------------------------------------------------------------
    def reset(self, x0, P0=None, t0: float = 0.0) -> None:
        """Start at x0 ((6,) base state or (n,) full state) with covariance P0 (same size;
        None: identity for the base block). Augmented states not given start at zero with
        the settings' initial std."""
        s = self.settings
        x0 = np.asarray(x0, dtype=float).ravel()
        if x0.shape not in ((6,), (self.n,)):
            raise ValueError(f"EKF.reset: x0 has shape {x0.shape}, expected (6,) or ({self.n},)")
        x = np.zeros(self.n)
        x[: x0.size] = x0
        P = np.zeros((self.n, self.n))
        if self.i_d is not None:
            P[self.i_d, self.i_d] = np.diag(np.square(s.disturbance_sigma0))
        if self.i_bg is not None:
            P[self.i_bg, self.i_bg] = s.gyro_bias_sigma0 ** 2
        if self.i_bp is not None:
            sig = s.gnss_bias_rw * math.sqrt(s.gnss_bias_tau / 2) if math.isfinite(s.gnss_bias_tau) else 0.0
            P[self.i_bp, self.i_bp] = np.eye(2) * sig ** 2
        if P0 is None:
            P[:6, :6] = np.eye(6)
        else:
            P0 = np.asarray(P0, dtype=float)
            if P0.shape not in ((6, 6), (self.n, self.n), (x0.size, x0.size)):
                raise ValueError(f"EKF.reset: P0 has shape {P0.shape}, expected (6, 6) or ({self.n}, {self.n})")
            k = P0.shape[0]
            P[:k, :k] = P0
        x[2] = wrap_angle(x[2])
        self.x, self.P, self.t = x, 0.5 * (P + P.T), float(t0)
        self._history: list[_Op] = []
        self._u_act = np.zeros(4)   # thrust of the filter's thruster lag, N

    def estimate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(eta_hat (3,), nu_hat (3,), P (6, 6) of [eta; nu]) at the filter time ``self.t``."""
        return self.x[:3].copy(), self.x[3:6].copy(), self.P[:6, :6].copy()

    def disturbance(self) -> np.ndarray | None:
        """Estimated body-frame disturbance [dX, dY, dN] (N, N, N m), or None if not estimated."""
        return None if self.i_d is None else self.x[self.i_d].copy()

    # --- model ----------------------------------------------------------------------------
    def _predict_once(self, u_thr: np.ndarray, dt: float) -> None:
        """One sub-step (dt <= max_predict_dt) by the compiled kernel: RK4 mean, Phi = expm(F
        dt) to third order (||F dt|| <= 0.15 at 3 m/s and dt = 0.05 s: truncation error <
        3e-5), Qd = int_0^dt Phi(s) Qc Phi(s)' ds by the trapezoid rule, O(dt^3)."""
        self.x, self.P = _kernels.predict_once(self.x, self.P, u_thr, dt, self._prm, self._Bm, self._qc,
                                               self._k_d, self._k_bp, self.settings.gnss_bias_tau)
        self.t += dt

    def _predict(self, u_thr: np.ndarray, dt: float, record: bool = True) -> None:
        u_thr = np.asarray(u_thr, dtype=float)
        steps = max(1, math.ceil(dt / self.settings.max_predict_dt - 1e-9))
        h = dt / steps
        for _ in range(steps):
            if record:
                self._history.append(_Op(self.t, self.x.copy(), self.P.copy(), "predict", u=u_thr.copy(), dt=h))
            self._predict_once(u_thr, h)

    def _predict_commanded(self, u_cmd: np.ndarray, dt: float) -> None:
        """Propagate by dt with the thrust u_cmd commanded (held): as it is, or through the
        thruster lag of the settings (each sub-step with the lagged thrust's mean over it,
        recorded so that a replay repeats it exactly)."""
        s = self.settings
        T, rate = s.thrust_time_constant, s.thrust_rate_limit
        if T <= 0 and not math.isfinite(rate):
            self._predict(u_cmd, dt)
            return
        u_cmd = np.asarray(u_cmd, dtype=float)
        steps = max(1, math.ceil(dt / s.max_predict_dt - 1e-9))
        h = dt / steps
        for _ in range(steps):
            u0 = self._u_act
            if T > 0:
                a = math.exp(-h / T)
                u1 = u_cmd + (u0 - u_cmd) * a
                mean = u_cmd + (u0 - u_cmd) * (T / h) * (1.0 - a)
            else:   # a ramp at the slew rate up to the command (within h when not "fast" below)
                du = u_cmd - u0
                u1, mean = u_cmd.copy(), u_cmd - du * np.abs(du) / (2.0 * rate * h)
            lim = rate * h
            fast = np.abs(u1 - u0) > lim
            if fast.any():   # slew-limited: a ramp at the rate, its mean the midpoint
                u1 = np.where(fast, u0 + np.sign(u1 - u0) * lim, u1)
                mean = np.where(fast, 0.5 * (u0 + u1), mean)
            self._predict(mean, h)
            self._u_act = u1

    def predict(self, u_thr, dt: float) -> None:
        """Propagate the estimate by dt (s) with the thrust u_thr (4,) N commanded (held
        constant; through the settings' thruster lag if it has one)."""
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"EKF.predict: dt = {dt!r}: must be a finite number >= 0")
        if dt > 0:
            self._predict_commanded(np.asarray(u_thr, dtype=float), dt)
            self._trim()

    # --- updates ----------------------------------------------------------------------------
    def _H_and_residual(self, m: Measurement) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = self.settings
        if m.kind == "gnss":
            H = np.zeros((2, self.n))
            H[0, 0] = H[1, 1] = 1.0
            pred = self.x[:2].copy()
            if self.i_bp is not None:
                H[:, self.i_bp] = np.eye(2)
                pred += self.x[self.i_bp]
            y = m.value - pred
            R = np.eye(2) * s.gnss_sigma ** 2
        elif m.kind == "heading":
            H = np.zeros((1, self.n))
            H[0, 2] = 1.0
            y = np.array([wrap_angle(m.value[0] - self.x[2])])
            R = np.array([[s.heading_sigma ** 2]])
        else:
            H = np.zeros((1, self.n))
            H[0, 5] = 1.0
            pred = self.x[5]
            if self.i_bg is not None:
                H[0, self.i_bg] = 1.0
                pred += self.x[self.i_bg]
            y = np.array([m.value[0] - pred])
            R = np.array([[s.gyro_sigma ** 2]])
        if m.R is not None:
            R = np.ascontiguousarray(np.atleast_2d(np.asarray(m.R, dtype=float)))
        if R.shape != (y.size, y.size):
            raise ValueError(f"Measurement {m.kind!r}: R has shape {R.shape}, expected ({y.size}, {y.size})")
        return H, np.asarray(y, dtype=float), R

    def _update_now(self, m: Measurement) -> bool:
        """The measurement update with H, y, R of ``_H_and_residual`` (compiled kernel,
        Joseph form); False if gated out."""
        H, y, R = self._H_and_residual(m)
        x, P, S, nis, ok = _kernels.update(self.x, self.P, H, y, R, self.settings.gate_chi2)
        self.last_innovation[m.kind] = (y, S)
        if not ok:
            self.stats["rejected"] += 1
            return False
        self.x, self.P = x, P
        self.stats[m.kind] += 1
        return True

    def update(self, m: Measurement) -> bool:
        """Fuse one reading. A stamp before the filter time is fused at its stamp by rollback
        and replay; a stamp after it is fused at once (the caller should have predicted to
        it; ``step`` does). Returns False if the reading was gated out or too old."""
        if m.stamp >= self.t - _EPS_T:
            self._history.append(_Op(self.t, self.x.copy(), self.P.copy(), "update", meas=m))
            return self._update_now(m)
        return self._update_delayed(m)

    def update_gnss(self, p, stamp: float, R=None) -> bool:
        """GNSS position [x, y] (m, NED) valid at ``stamp`` (s); R (2, 2) m^2 or None."""
        return self.update(Measurement("gnss", stamp, np.asarray(p, dtype=float), R))

    def update_heading(self, psi: float, stamp: float, R=None) -> bool:
        """Compass heading psi (rad) valid at ``stamp``; innovation wrapped to (-pi, pi]."""
        return self.update(Measurement("heading", stamp, np.array([psi], dtype=float), R))

    def update_gyro(self, r: float, stamp: float, R=None) -> bool:
        """Gyro yaw rate r (rad/s) valid at ``stamp``."""
        return self.update(Measurement("gyro", stamp, np.array([r], dtype=float), R))

    def _update_delayed(self, m: Measurement) -> bool:
        hist = self._history
        # first recorded op that ends after the stamp (predict) or lies after it (update)
        k = next((i for i, op in enumerate(hist)
                  if (op.kind == "predict" and op.t + op.dt > m.stamp + _EPS_T)
                  or (op.kind == "update" and op.t > m.stamp + _EPS_T)), None)
        if k is None or hist[k].t > m.stamp + _EPS_T:
            self.stats["too_old"] += 1  # older than the history
            return False
        self.stats["replayed"] += 1
        tail = hist[k:]
        del hist[k:]
        first = tail[0]
        self.x, self.P, self.t = first.x.copy(), first.P.copy(), first.t
        ok = None
        for op in tail:
            if op.kind == "predict":
                t_end = op.t + op.dt
                if ok is None and m.stamp < t_end - _EPS_T:
                    if m.stamp > self.t + _EPS_T:
                        self._predict(op.u, m.stamp - self.t)
                    hist.append(_Op(self.t, self.x.copy(), self.P.copy(), "update", meas=m))
                    ok = self._update_now(m)
                rest = t_end - self.t
                if rest > _EPS_T:
                    self._predict(op.u, rest)
                self.t = t_end  # no drift from the split
            else:
                if ok is None:
                    hist.append(_Op(self.t, self.x.copy(), self.P.copy(), "update", meas=m))
                    ok = self._update_now(m)
                hist.append(_Op(self.t, self.x.copy(), self.P.copy(), "update", meas=op.meas))
                self._update_now(op.meas)
        if ok is None:
            hist.append(_Op(self.t, self.x.copy(), self.P.copy(), "update", meas=m))
            ok = self._update_now(m)
        return bool(ok)

    def _trim(self) -> None:
        t_min = self.t - self.settings.history_s
        hist = self._history
        k = 0
        while k < len(hist) and hist[k].t < t_min - _EPS_T:
            k += 1
        if k:
            del hist[:k]

    # --- convenience -------------------------------------------------------------------------
    def step(self, t: float, measurements: Iterable[Measurement], u_applied
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance the filter to time t and fuse ``measurements``.

        ``u_applied`` (4,) N is the thrust commanded since the previous call (zero-order
        hold over [self.t, t]; through the settings' thruster lag if it has one). Readings
        are taken in stamp order: those stamped in (self.t, t] are fused on the way (predict
        to the stamp, update, go on), those stamped at or before self.t by rollback and
        replay, any stamped after t at once (as if at the filter time). Returns
        ``estimate()`` at t.
        """
        if t < self.t - _EPS_T:
            raise ValueError(f"EKF.step: t = {t!r} is before the filter time {self.t!r}")
        u = np.asarray(u_applied, dtype=float)
        for m in sorted(measurements, key=lambda m: m.stamp):
            if self.t + _EPS_T < m.stamp <= t + _EPS_T:
                self._predict_commanded(u, m.stamp - self.t)
            self.update(m)
        if t > self.t + _EPS_T:
            self._predict_commanded(u, t - self.t)
        self.t = max(self.t, float(t))
        self._trim()
        return self.estimate()


def nees(x_true: Sequence[float], x_hat: Sequence[float], P: np.ndarray) -> float:
    """Normalised estimation error squared e' P^-1 e with the heading error wrapped
    (x = [x, y, psi, u, v, r] or any prefix of length P.shape[0])."""
    e = np.asarray(x_true, dtype=float)[: P.shape[0]] - np.asarray(x_hat, dtype=float)[: P.shape[0]]
    if e.size > 2:
        e[2] = wrap_angle(e[2])
    return float(e @ np.linalg.solve(P, e))


class Navigator:
    """An agent's own state estimate: the EKF on its design model, fed the measurements its
    vessel's sensors delivered (``controllers.protocol.Measurements``) and the thrust the
    agent *commanded* (zero-order hold from one control instant to the next). It never sees
    the true state or the thrust the thrusters actually produce: a lagging thruster, or a
    dead one the vessel was not told of, shows up only through the measurements. A fault
    the vessel was told of (``controllers.fault_tolerance``) is in the thrust it is fed.

    ``initial``: ((x, y, psi), (u, v, r)) the filter starts from at t0 (the scenario's
    initial state: what the crew would enter before casting off).

    Integrity (``integrity``: EKFSettings, optional). The estimate handed to the controller
    comes from ``ekf`` (the control filter), whatever its tuning; a filter tuned for control
    need not state its error honestly (the design-model EKF on the field plant: NEES 54 with
    GNSS, 110-370 in a dropout). A second EKF, ``integrity_ekf``, with settings whose stated
    covariance holds on the plant (the field preset's: the thrusters' lag in the prediction,
    acceleration noise set by the NEES), is fed the same readings and thrust. Its estimate
    is the better one of where the vessel is, and ``uncertainty()`` gives how far the
    control estimate may be off: the offset between the two and the integrity filter's
    position sigma. The agent's planner keeps a margin from them (``controllers.agent``)."""

    def __init__(self, params: FossenParams, settings: EKFSettings | None = None,
                 initial=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), t0: float = 0.0,
                 integrity: EKFSettings | None = None) -> None:
        self.params = params
        self.ekf = EKF(params, settings)
        self.integrity_ekf = None if integrity is None else EKF(params, integrity)
        self.initial = (np.asarray(initial[0], dtype=float), np.asarray(initial[1], dtype=float))
        self.t0 = float(t0)
        self.reset()

    def reset(self) -> None:
        for e in (self.ekf, self.integrity_ekf):
            if e is not None:
                e.reset(np.r_[self.initial[0], self.initial[1]], None, self.t0)
        self.u_cmd = np.zeros(4)
        self._uncertainty = (0.0, math.sqrt(2.0))   # P0 = identity

    def uncertainty(self) -> tuple[float, float] | None:
        """(|p_control - p_integrity| m, integrity position sigma m) at the latest
        ``observe``; None without an integrity filter."""
        return None if self.integrity_ekf is None else self._uncertainty

    def commanded(self, u) -> None:
        """The thrust the agent sends from now on (N): held until the next call."""
        p = self.params
        self.u_cmd = np.clip(np.nan_to_num(np.asarray(u, dtype=float).reshape(-1)), p.thrust_min, p.thrust_max)

    def observe(self, meas) -> tuple:
        """(Observation at meas.t, (eta, nu, position sigma m)) after fusing every batch."""
        from controllers.protocol import Observation

        eta, nu, P = self._fuse(self.ekf, meas)
        sigma = float(np.sqrt(max(0.0, P[0, 0] + P[1, 1])))
        if self.integrity_ekf is not None:
            eta_i, _, P_i = self._fuse(self.integrity_ekf, meas)
            self._uncertainty = (float(np.hypot(*(eta[:2] - eta_i[:2]))),
                                 float(np.sqrt(max(0.0, P_i[0, 0] + P_i[1, 1]))))
        return Observation(float(meas.t), eta, nu), sigma

    def _fuse(self, ekf: EKF, meas) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every batch of ``meas`` through one filter, then on to meas.t: its estimate."""
        for t_arrival, readings in meas.batches:
            ekf.step(max(float(t_arrival), ekf.t), readings, self.u_cmd)
        return ekf.step(max(float(meas.t), ekf.t), [], self.u_cmd)
