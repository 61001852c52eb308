"""The nominal plant reproduces the Fossen model, eq. (1)-(7), through `testbed replay`,
checked against a reference written here from the equations (not the project's
`controllers/fossen.py`), and against the energy balance.

Independent reference: M nu_dot + C(nu) nu + D nu = tau (eq. 1), eta_dot = R(psi) nu
(eq. 2), M = diag(m11, m22, m33), D = diag(Xu, Yv, Nr) (eq. 3-4), C(nu) of eq. (5) for a
diagonal M, tau from the thruster geometry of eq. (32) as forces at points (N = x F_y -
y F_x), parameters read from models/roboat/params.yaml by yaml, integrated by solve_ivp
(DOP853, rtol 1e-10) piecewise over the thrust changes. So a sign error shared by the plant
and the design model (they both read controllers/fossen.py) fails here.

Tolerance (acceptance): 1e-4 m in position and 1e-4 rad in heading at the default physics
settings. Measured with the default 4 ms RK4 step: about 1e-5 m for +-20 N random thrust
over 60 s (yaw rates up to ~20 rad/s), ~1e-9 m for the milder manoeuvres.

Energy: kinetic energy T = nu' M nu / 2 obeys dT/dt = nu' tau - nu' D nu, because C(nu)
is skew-symmetric (nu' C(nu) nu = 0: the Coriolis terms do no work).
"""

import math

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from conftest import ROOT, run_cli

POS_TOL = 1e-4   # m
PSI_TOL = 1e-4   # rad

P = yaml.safe_load((ROOT / "models" / "roboat" / "params.yaml").read_text())
M = np.diag([P["m11"], P["m22"], P["m33"]])
D = np.diag([P["Xu"], P["Yv"], P["Nr"]])
# eq. (32) as geometry (NED body frame, x forward, y starboard): u1 port and u2 starboard at
# y = -+a/2 push forward; u3 bow and u4 stern at x = +-b/2 push to starboard
POINTS = np.array([[0.0, -P["a"] / 2], [0.0, P["a"] / 2], [P["b"] / 2, 0.0], [-P["b"] / 2, 0.0]])
DIRS = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
B = np.vstack([DIRS[:, 0], DIRS[:, 1], POINTS[:, 0] * DIRS[:, 1] - POINTS[:, 1] * DIRS[:, 0]])


def C(nu):
    """eq. (5): Coriolis-centripetal matrix of the rigid body + added mass, diagonal M."""
    u, v, _ = nu
    return np.array([[0.0, 0.0, -M[1, 1] * v],
                     [0.0, 0.0, M[0, 0] * u],
                     [M[1, 1] * v, -M[0, 0] * u, 0.0]])


def f(x, thrust):
    psi, nu = x[2], x[3:]
    R = np.array([[math.cos(psi), -math.sin(psi), 0.0], [math.sin(psi), math.cos(psi), 0.0], [0.0, 0.0, 1.0]])
    nu_dot = np.linalg.solve(M, B @ thrust - C(nu) @ nu - D @ nu)
    return np.concatenate([R @ nu, nu_dot])


def reference(times, u, duration, dt, x0=(0, 0, 0, 0, 0, 0)):
    """Rows [t, x, y, psi, u, v, r] at every dt from 0, thrust u[k] held from times[k]."""
    t_out = np.arange(int(math.floor(duration / dt + 1e-9)) + 1) * dt
    edges = sorted(set([0.0, *[t for t in times if 0 < t < duration], duration]))
    x = np.asarray(x0, dtype=float)
    rows = {}
    for t0, t1 in zip(edges[:-1], edges[1:]):
        k = int(np.searchsorted(times, t0 + 1e-12, side="right") - 1)
        sol = solve_ivp(lambda t, s: f(s, u[k]), (t0, t1), x, method="DOP853", rtol=1e-10, atol=1e-12,
                        dense_output=True)
        for t in t_out[(t_out >= t0 - 1e-12) & (t_out <= t1 + 1e-12)]:
            rows.setdefault(round(t, 9), sol.sol(t))
        x = sol.y[:, -1]
    return np.array([[t, *rows[round(t, 9)]] for t in t_out])


def _write_thrust(path, times, u):
    with open(path, "w") as fh:
        fh.write("t,u1,u2,u3,u4\n")
        for t, row in zip(times, u):
            fh.write(f"{float(t)!r}," + ",".join(repr(float(v)) for v in row) + "\n")


def _replay(tmp_path, times, u, duration, initial="0,0,0,0,0,0", dt=0.1):
    thr = tmp_path / "thrust.csv"
    out = tmp_path / "out.csv"
    _write_thrust(thr, times, u)
    res = run_cli("replay", "--thrust", thr, "--duration", duration, "--dt", dt,
                  "--plant", "nominal", "--initial", initial, "--out", out)
    assert res.returncode == 0, res.stderr
    header = out.read_text().splitlines()[0]
    assert header == "t,x,y,psi,u,v,r"
    return np.loadtxt(out, delimiter=",", skiprows=1)


def _check(plant, ref, dt):
    assert plant.shape == ref.shape
    np.testing.assert_allclose(plant[:, 0], np.arange(len(plant)) * dt, atol=1e-9)
    pos = np.max(np.hypot(plant[:, 1] - ref[:, 1], plant[:, 2] - ref[:, 2]))
    psi = np.max(np.abs(plant[:, 3] - ref[:, 3]))
    assert pos < POS_TOL, f"position error {pos:.3e} m"
    assert psi < PSI_TOL, f"heading error {psi:.3e} rad"
    return pos, psi


def test_reference_geometry_is_eq_32():
    """The test's own thrust map, from the thruster positions: forward thrust on both surge
    thrusters is pure surge, u1 (port) alone turns to starboard (psi increases), u3 (bow)
    alone pushes to starboard and turns to starboard."""
    np.testing.assert_allclose(B @ [1, 1, 0, 0], [2, 0, 0])
    assert (B @ [1, 0, 0, 0])[2] > 0 and (B @ [0, 1, 0, 0])[2] < 0
    np.testing.assert_allclose(B @ [0, 0, 1, 0], [0, 1, P["b"] / 2])
    np.testing.assert_allclose(B @ [0, 0, 1, 1], [0, 2, 0])


def test_design_model_matches_the_reference(design_params):
    """controllers/fossen.py (what the controllers plan with) against the equations here, at
    random states and thrusts: the same derivative to rounding."""
    from controllers.fossen import coriolis, state_derivative

    rng = np.random.default_rng(7)
    np.testing.assert_allclose(design_params.B, B, atol=1e-15)
    for _ in range(200):
        x = rng.uniform(-3, 3, 6)
        thr = rng.uniform(-20, 20, 4)
        np.testing.assert_allclose(state_derivative(x, thr, design_params), f(x, thr), rtol=1e-12, atol=1e-12)
        nu = x[3:]
        Cp = coriolis(nu, design_params)
        np.testing.assert_allclose(Cp, -Cp.T, atol=1e-12)            # skew-symmetric
        assert abs(nu @ Cp @ nu) < 1e-9 and abs(nu @ C(nu) @ nu) < 1e-9   # no work


@pytest.mark.parametrize("seed", [11, 2024])
def test_random_piecewise_thrust(tmp_path, seed):
    rng = np.random.default_rng(seed)
    times = np.arange(0.0, 60.0, 2.0)
    u = rng.uniform(-20.0, 20.0, size=(len(times), 4))
    plant = _replay(tmp_path, times, u, 60.0)
    _check(plant, reference(times, u, 60.0, 0.1), 0.1)
    assert np.abs(plant[:, 6]).max() > 5.0          # it really spun: the Coriolis terms mattered


def test_turning_manoeuvre_off_grid_changes(tmp_path):
    # surge with a yaw moment, changes at times that do not fall on the physics grid
    times = np.array([0.0, 3.0037, 17.5013, 31.2])
    u = np.array([[8.0, 8.0, 0.0, 0.0], [10.0, 4.0, 2.0, -2.0], [4.0, 10.0, -1.5, 1.5],
                  [6.0, 6.0, 0.0, 0.0]])
    plant = _replay(tmp_path, times, u, 45.0, dt=0.25)
    _check(plant, reference(times, u, 45.0, 0.25), 0.25)
    assert np.ptp(plant[:, 3]) > 1.0  # it really turned
    # u1 > u2 (port pushes harder) turns to starboard: psi increases over 3-17.5 s
    k0, k1 = int(4 / 0.25), int(17 / 0.25)
    assert plant[k1, 3] > plant[k0, 3]


def test_constant_thrust_steady_state(tmp_path):
    times = np.array([0.0])
    u = np.array([[5.0, 5.0, 0.0, 0.0]])
    plant = _replay(tmp_path, times, u, 40.0, initial="1,2,0.5,0,0,0")
    _check(plant, reference(times, u, 40.0, 0.1, x0=[1, 2, 0.5, 0, 0, 0]), 0.1)
    # terminal surge speed = 10 N / Xu (exact for straight running)
    u_inf = 10.0 / P["Xu"]
    assert plant[-1, 4] == pytest.approx(u_inf * (1 - np.exp(-40.0 * P["Xu"] / P["m11"])), rel=1e-6)


def _energy_run(thrust_of_t, x0, duration):
    """The plant stepped one physics step at a time: (t, nu, thrust) at every step."""
    from testbed.plant.plant import Plant
    from testbed.plant.vessel_model import VesselParams

    pl = Plant([("a", VesselParams.load())])
    pl.reset({"a": (tuple(x0[:3]), tuple(x0[3:]))})
    dt = pl.model.opt.timestep
    n = int(round(duration / dt))
    t, nu, thr = np.empty(n + 1), np.empty((n + 1, 3)), np.empty((n + 1, 4))
    for k in range(n + 1):
        t[k] = pl.time
        nu[k] = pl.vessel_state("a")[1]
        thr[k] = thrust_of_t(pl.time)
        pl.set_thrust("a", thr[k])
        if k < n:
            pl.step(1)
    return t, nu, thr


def _kinetic(nu):
    return 0.5 * np.einsum("ki,ij,kj->k", nu, M, nu)


def test_energy_balance_coasting():
    """No thrust: the kinetic-energy loss equals the energy dissipated by the damping
    (integral of nu' D nu); Coriolis terms do no work although the hull yaws and sways."""
    t, nu, _ = _energy_run(lambda t: np.zeros(4), [0, 0, 0.3, 1.2, -0.6, 1.5], 20.0)
    T = _kinetic(nu)
    diss = np.concatenate([[0.0], np.cumsum(np.diff(t) * 0.5 * (np.einsum("ki,ij,kj->k", nu, D, nu)[1:]
                                                                 + np.einsum("ki,ij,kj->k", nu, D, nu)[:-1]))])
    assert T[-1] < 0.05 * T[0]                     # most of it is gone
    np.testing.assert_allclose(T[0] - T, diss, rtol=0, atol=2e-5 * T[0])


def test_energy_balance_with_thrust():
    """With thrust: dT/dt = nu' B u - nu' D nu (the thrust's power minus the damping's),
    over 30 s of changing thrust that spins and sways the hull."""
    rng = np.random.default_rng(3)
    levels = rng.uniform(-12, 12, size=(15, 4))
    t, nu, thr = _energy_run(lambda t: levels[min(int(t / 2.0 + 1e-9), 14)], [0, 0, 0, 0, 0, 0], 30.0)
    power = np.einsum("ki,ki->k", nu, thr @ B.T) - np.einsum("ki,ij,kj->k", nu, D, nu)
    # thrust held over each step: the power of step k is the trapezoid with step k's thrust
    p_step = (np.einsum("ki,ki->k", nu[:-1], thr[:-1] @ B.T) + np.einsum("ki,ki->k", nu[1:], thr[:-1] @ B.T)) / 2 \
        - (np.einsum("ki,ij,kj->k", nu[:-1], D, nu[:-1]) + np.einsum("ki,ij,kj->k", nu[1:], D, nu[1:])) / 2
    work = np.concatenate([[0.0], np.cumsum(np.diff(t) * p_step)])
    T = _kinetic(nu)
    assert np.abs(nu[:, 2]).max() > 1.0 and np.ptp(T) > 1.0
    assert np.isfinite(power).all()
    np.testing.assert_allclose(T - T[0], work, rtol=0, atol=1e-4 * np.ptp(T))


def test_rk4_step_is_four_state_derivative_calls_bit_for_bit():
    """``rk4_step`` (float arithmetic) against classical RK4 written with ``state_derivative``
    on arrays: identical bits over random states, thrusts, disturbances, steps, substeps."""
    from controllers.fossen import FossenParams, rk4_step, state_derivative

    p = FossenParams.from_yaml(ROOT / "models" / "roboat" / "params.yaml")
    rng = np.random.default_rng(5)
    for k in range(500):
        x0 = rng.normal(0, 2, 6)
        u = rng.uniform(-20, 20, 4)
        d = rng.normal(0, 1, 3) if k % 2 else None
        sub, ts = int(rng.integers(1, 6)), float(rng.uniform(0.01, 0.5))
        h, x = ts / sub, x0.copy()
        for _ in range(sub):
            k1 = state_derivative(x, u, p, d)
            k2 = state_derivative(x + 0.5 * h * k1, u, p, d)
            k3 = state_derivative(x + 0.5 * h * k2, u, p, d)
            k4 = state_derivative(x + h * k3, u, p, d)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        np.testing.assert_array_equal(rk4_step(x0, u, p, ts, d=d, substeps=sub), x)
