"""The design model: the 3-DOF Fossen manoeuvring model of eq. (1)-(7), (22), (32).

This is the model the controllers are designed on. It is pure numpy (+ CasADi for the
symbolic version) and never imports MuJoCo or the plant, so every difference between it
and the plant is deliberate and measurable.

Frames: NED. eta = [x, y, psi] (x north, y east, psi clockwise from north, rad);
nu = [u, v, r] in the body frame (surge forward, sway to starboard, yaw rate clockwise).
State x = [eta; nu] (6,), input u_thr (4,) one force per thruster in N.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

_TABLE_I_FIELDS = ("m11", "m22", "m33", "Xu", "Yv", "Nr")


@dataclasses.dataclass(frozen=True)
class FossenParams:
    """Parameters of the design model. Units SI; values usually from models/roboat/params.yaml."""

    m11: float
    """Surge mass incl. added mass, kg (> 0)."""
    m22: float
    """Sway mass incl. added mass, kg (> 0)."""
    m33: float
    """Yaw inertia incl. added inertia, kg m^2 (> 0)."""
    Xu: float
    """Linear surge damping, N s/m (>= 0)."""
    Yv: float
    """Linear sway damping, N s/m (>= 0)."""
    Nr: float
    """Linear yaw damping, N m s/rad (>= 0)."""
    a: float = 0.90
    """Thruster geometry of eq. (32), m (> 0): yaw arm of the surge thrusters is a/2."""
    b: float = 0.45
    """Thruster geometry of eq. (32), m (> 0): yaw arm of the sway thrusters is b/2."""
    thrust_min: float = -20.0
    """Lower thrust bound per thruster, N (< thrust_max)."""
    thrust_max: float = 20.0
    """Upper thrust bound per thruster, N (> thrust_min)."""

    def __post_init__(self) -> None:
        for name in ("m11", "m22", "m33", "a", "b"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f"FossenParams.{name} = {val!r}: must be a finite number > 0")
        for name in ("Xu", "Yv", "Nr"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val >= 0):
                raise ValueError(f"FossenParams.{name} = {val!r}: must be a finite number >= 0")
        if not (math.isfinite(self.thrust_min) and math.isfinite(self.thrust_max)
                and self.thrust_min < self.thrust_max):
            raise ValueError(
                f"FossenParams.thrust_min/thrust_max = {self.thrust_min!r}/{self.thrust_max!r}: "
                "must be finite with thrust_min < thrust_max")

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "<mapping>") -> "FossenParams":
        """Build from a mapping that may hold more keys (e.g. the full params.yaml)."""
        names = {f.name for f in dataclasses.fields(cls)}
        missing = [k for k in _TABLE_I_FIELDS if k not in data]
        if missing:
            raise ValueError(f"{source}: missing design-model field(s) {missing}")
        kwargs = {k: float(v) for k, v in data.items() if k in names}
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls, path: str | Path) -> "FossenParams":
        import yaml

        path = Path(path)
        with path.open() as fh:
            data = yaml.safe_load(fh)
        if not isinstance(data, Mapping):
            raise ValueError(f"{path}: expected a mapping of parameter names to values")
        return cls.from_mapping(data, source=str(path))

    def replace(self, **changes: float) -> "FossenParams":
        return dataclasses.replace(self, **changes)

    # --- matrices --------------------------------------------------------------------------
    @property
    def M(self) -> np.ndarray:
        """Mass matrix, eq. (4)."""
        return np.diag([self.m11, self.m22, self.m33])

    @property
    def D(self) -> np.ndarray:
        """Linear damping matrix, eq. (6)."""
        return np.diag([self.Xu, self.Yv, self.Nr])

    @functools.cached_property
    def B(self) -> np.ndarray:
        """Thrust-to-wrench map, eq. (32): tau = B u_thr (built once, read-only)."""
        a, b = self.a, self.b
        B = np.array([[1.0, 1.0, 0.0, 0.0],
                      [0.0, 0.0, 1.0, 1.0],
                      [a / 2, -a / 2, b / 2, -b / 2]])
        B.setflags(write=False)
        return B

    @property
    def u_min(self) -> np.ndarray:
        return np.full(4, self.thrust_min)

    @property
    def u_max(self) -> np.ndarray:
        return np.full(4, self.thrust_max)


def rotation(psi: float) -> np.ndarray:
    """R(psi) of eq. (3): body velocities to NED rates."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def coriolis(nu: np.ndarray, p: FossenParams) -> np.ndarray:
    """C(nu) of eq. (5)."""
    u, v, _ = nu
    return np.array([[0.0, 0.0, -p.m22 * v],
                     [0.0, 0.0, p.m11 * u],
                     [p.m22 * v, -p.m11 * u, 0.0]])


def nu_dot(nu: np.ndarray, tau: np.ndarray, p: FossenParams,
           d: np.ndarray | None = None) -> np.ndarray:
    """Body-frame acceleration from eq. (1): M^-1 (tau + d - C(nu) nu - D nu)."""
    u, v, r = nu
    t0, t1, t2 = tau if d is None else np.asarray(tau) + np.asarray(d)
    # C(nu) nu written out: [-m22 v r, m11 u r, m22 v u - m11 u v]
    return np.array([
        (t0 + p.m22 * v * r - p.Xu * u) / p.m11,
        (t1 - p.m11 * u * r - p.Yv * v) / p.m22,
        (t2 - (p.m22 - p.m11) * u * v - p.Nr * r) / p.m33,
    ])


def state_derivative(x: np.ndarray, u_thr: np.ndarray, p: FossenParams,
                     d: np.ndarray | None = None) -> np.ndarray:
    """x_dot = f(x, tau, d) of eq. (22) with tau = B u_thr (eq. 7)."""
    x = np.asarray(x, dtype=float)
    psi = x[2]
    nu = x[3:6]
    c, s = math.cos(psi), math.sin(psi)
    eta_dot = np.array([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]])
    tau = p.B @ np.asarray(u_thr, dtype=float)
    return np.concatenate([eta_dot, nu_dot(nu, tau, p, d)])


def rk4_step(x: np.ndarray, u_thr: np.ndarray, p: FossenParams, ts: float,
             d: np.ndarray | None = None, substeps: int = 1) -> np.ndarray:
    """Discretisation of eq. (23): classical RK4 with u held over ts.

    The same arithmetic as ``state_derivative`` on Python floats (six states: numpy's
    per-call overhead was most of the cost; the navigation filter calls this at 20 Hz per
    vessel). tau = B u is formed once (u is held). Bit-identical to four ``state_derivative``
    calls: the same operations in the same order (tests/test_plant_fossen.py)."""
    h = ts / substeps
    x0, x1, x2, x3, x4, x5 = (float(v) for v in np.asarray(x, dtype=float).reshape(6))
    tau = p.B @ np.asarray(u_thr, dtype=float)
    if d is not None:
        tau = tau + np.asarray(d, dtype=float)
    t0, t1, t2 = (float(v) for v in tau)
    m11, m22, m33, Xu, Yv, Nr = p.m11, p.m22, p.m33, p.Xu, p.Yv, p.Nr
    dm = m22 - m11
    cos, sin = math.cos, math.sin

    def f(psi, u, v, r):
        c, s_ = cos(psi), sin(psi)
        return (c * u - s_ * v, s_ * u + c * v, r,
                (t0 + m22 * v * r - Xu * u) / m11,
                (t1 - m11 * u * r - Yv * v) / m22,
                (t2 - dm * u * v - Nr * r) / m33)

    for _ in range(substeps):
        a = f(x2, x3, x4, x5)
        q = 0.5 * h
        b = f(x2 + q * a[2], x3 + q * a[3], x4 + q * a[4], x5 + q * a[5])
        c_ = f(x2 + q * b[2], x3 + q * b[3], x4 + q * b[4], x5 + q * b[5])
        e = f(x2 + h * c_[2], x3 + h * c_[3], x4 + h * c_[4], x5 + h * c_[5])
        w = h / 6.0
        x0 += w * (a[0] + 2 * b[0] + 2 * c_[0] + e[0])
        x1 += w * (a[1] + 2 * b[1] + 2 * c_[1] + e[1])
        x2 += w * (a[2] + 2 * b[2] + 2 * c_[2] + e[2])
        x3 += w * (a[3] + 2 * b[3] + 2 * c_[3] + e[3])
        x4 += w * (a[4] + 2 * b[4] + 2 * c_[4] + e[4])
        x5 += w * (a[5] + 2 * b[5] + 2 * c_[5] + e[5])
    return np.array([x0, x1, x2, x3, x4, x5])


# --- CasADi version (for NMPC) -------------------------------------------------------------

def casadi_dynamics(p: FossenParams):
    """CasADi Function f(x[6], u[4]) -> x_dot[6], eq. (22) with d = 0."""
    import casadi as ca

    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 4)
    psi, uu, vv, rr = x[2], x[3], x[4], x[5]
    tau = ca.mtimes(ca.DM(p.B), u)
    xdot = ca.vertcat(
        ca.cos(psi) * uu - ca.sin(psi) * vv,
        ca.sin(psi) * uu + ca.cos(psi) * vv,
        rr,
        (tau[0] + p.m22 * vv * rr - p.Xu * uu) / p.m11,
        (tau[1] - p.m11 * uu * rr - p.Yv * vv) / p.m22,
        (tau[2] - (p.m22 - p.m11) * uu * vv - p.Nr * rr) / p.m33,
    )
    return ca.Function("fossen_f", [x, u], [xdot], ["x", "u"], ["xdot"])


def casadi_rk4(p: FossenParams, ts: float, substeps: int = 1):
    """CasADi Function F(x, u) -> x(k+1): RK4 over ts (eq. 23)."""
    import casadi as ca

    f = casadi_dynamics(p)
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 4)
    h = ts / substeps
    xk = x
    for _ in range(substeps):
        k1 = f(xk, u)
        k2 = f(xk + 0.5 * h * k1, u)
        k3 = f(xk + 0.5 * h * k2, u)
        k4 = f(xk + h * k3, u)
        xk = xk + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("fossen_rk4", [x, u], [xk], ["x", "u"], ["x_next"])


def wrap_angle(a):
    """Wrap to (-pi, pi]. A Python or numpy float is wrapped with float arithmetic (Python's
    % is numpy's mod, so the result is bit-identical, 30x faster); arrays with numpy."""
    if isinstance(a, (float, int)):
        w = (float(a) + math.pi) % (2 * math.pi) - math.pi
        return math.pi if w == -math.pi else w
    w = np.mod(np.asarray(a, dtype=float) + np.pi, 2 * np.pi) - np.pi
    w = np.where(w == -np.pi, np.pi, w)
    return w if np.ndim(w) else float(w)
