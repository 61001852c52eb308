"""Sensor models (testbed/world/sensors.py) and the navigation EKF (controllers/navigation.py).

The EKF consistency run simulates the design model (controllers.fossen.rk4_step) for 200 s
with random thrust known to the filter and white force noise unknown to it (the process
noise the filter's Q describes), samples the default sensors (RTK GNSS 10 Hz with 0.05 s
latency, compass 10 Hz, gyro 50 Hz) and runs the EKF at 10 Hz, with a 10 s GNSS dropout.
"""

import math

import numpy as np
import pytest

from conftest import ROOT
from controllers.fossen import FossenParams, rk4_step, wrap_angle
from controllers.navigation import EKF, EKFSettings, Measurement, nees
from testbed.world.sensors import (GNSS, CompassSettings, Compass, GNSSSettings, Gyro, GyroSettings,
                             SensorSuite)

DT_PHYS = 0.02  # s, truth and sensor call grid (= the gyro's 50 Hz)
NAV_EVERY = 5  # EKF at 10 Hz
T_RUN = 200.0  # s
DROPOUT = (100.0, 110.0)  # s, GNSS dropout in the consistency run
ACCEL_NOISE = EKFSettings().accel_noise  # truth force noise = the filter's Q (densities)


def _still(sensor, t_end, dt=0.01, eta=(1.0, 2.0, 0.5), nu=(0.0, 0.0, 0.1)):
    """Call a sensor on a fixed grid with a constant true state; return all readings."""
    out = []
    for k in range(int(round(t_end / dt)) + 1):
        out += sensor.sample(k * dt, np.array(eta), np.array(nu))
    return out


# --- sensors ------------------------------------------------------------------------------

def test_settings_validation():
    for cls, kw, field in [(GNSSSettings, dict(sigma=-1), "sigma"), (GNSSSettings, dict(rate_hz=0), "rate_hz"),
                           (GNSSSettings, dict(dropouts=((3, 1),)), "dropouts"),
                           (CompassSettings, dict(latency=-0.1), "latency"),
                           (GyroSettings, dict(noise_density=math.nan), "noise_density"),
                           (EKFSettings, dict(accel_noise=(1, -1, 1)), "accel_noise"),
                           (EKFSettings, dict(max_predict_dt=0), "max_predict_dt")]:
        with pytest.raises(ValueError, match=field):
            cls(**kw)
    with pytest.raises(ValueError, match="kind"):
        Measurement("lidar", 0.0, np.zeros(2))


def test_gnss_noise_std_matches_setting():
    s = GNSSSettings.rtk(sigma=0.02, bias_rw=0.0)
    ms = _still(GNSS(s, np.random.default_rng(0)), 300.0)
    err = np.array([m.value for m in ms]) - [1.0, 2.0]
    assert len(ms) == 3000  # ticks 0, 0.1, ..., 300 s; the last is still in its 0.05 s latency
    np.testing.assert_allclose(err.std(axis=0), s.sigma, rtol=0.10)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * s.sigma / math.sqrt(len(ms)))


def test_gnss_bias_is_gauss_markov_with_stated_std():
    s = GNSSSettings.standard(sigma=0.0, rate_hz=1.0, latency=0.0)
    assert s.bias_std == pytest.approx(1.5, rel=0.01)
    # many independent receivers, one sample each after 100 s: stationary std
    vals = np.array([_still(GNSS(s, np.random.default_rng(i)), 100.0, dt=1.0)[-1].value for i in range(300)])
    np.testing.assert_allclose(vals.std(axis=0), s.bias_std, rtol=0.15)


def test_gyro_noise_and_compass_wrap():
    g = GyroSettings(bias_rw=0.0, bias=0.01)
    ms = _still(Gyro(g, np.random.default_rng(1)), 60.0)
    r = np.array([m.value[0] for m in ms])
    assert r.mean() == pytest.approx(0.1 + 0.01, abs=4 * g.sigma / math.sqrt(len(r)))
    assert r.std() == pytest.approx(g.noise_density * math.sqrt(g.rate_hz), rel=0.10)
    ms = _still(Compass(CompassSettings(sigma=0.05), np.random.default_rng(2)), 30.0, eta=(0, 0, math.pi - 0.01))
    psi = np.array([m.value[0] for m in ms])
    assert np.all((psi > -math.pi) & (psi <= math.pi)) and (psi < 0).any() and (psi > 0).any()
    assert np.abs(wrap_angle(psi - (math.pi - 0.01))).std() < 0.06


def test_rates_latency_and_clocks():
    suite = SensorSuite.from_settings(np.random.default_rng(0), gnss=GNSSSettings(latency=0.05, phase=0.03))
    ms, call_t = [], []
    for k in range(1001):  # 10 s at 100 Hz
        t = 0.01 * k
        got = suite.sample(t, np.zeros(3), np.zeros(3))
        ms += got
        call_t += [t] * len(got)
    by = {kind: [(m, tc) for m, tc in zip(ms, call_t) if m.kind == kind] for kind in ("gnss", "heading", "gyro")}
    # GNSS: ticks at 0.03 + 0.1 k up to 9.93 (100), released 0.05 s later (the last at 9.98)
    assert len(by["gnss"]) == 100
    for m, tc in by["gnss"]:
        assert tc == pytest.approx(m.stamp + 0.05)
        assert (m.stamp - 0.03) * 10 == pytest.approx(round((m.stamp - 0.03) * 10))
    assert len(by["heading"]) == 101 and len(by["gyro"]) == 501
    assert all(m.stamp == tc for m, tc in by["gyro"])
    # calls slower than the gyro: samples collapse to one per call
    gy = Gyro(GyroSettings(), np.random.default_rng(0))
    assert len(_still(gy, 10.0, dt=0.1)) == 101 and gy.stats["collapsed"] == 400


def test_gnss_dropouts_scheduled_and_random():
    s = GNSSSettings(dropouts=((3.0, 5.5),), latency=0.0)
    stamps = [m.stamp for m in _still(GNSS(s, np.random.default_rng(0)), 10.0)]
    assert stamps and not any(3.0 <= t < 5.5 for t in stamps)
    assert any(t < 3.0 for t in stamps) and any(t >= 5.5 for t in stamps)
    # random outages: rate 0.02 /s, mean 5 s -> unavailable fraction ~ 0.1 / 1.1 = 9 %
    s = GNSSSettings(outage_rate=0.02, outage_mean_duration=5.0, rate_hz=2.0)
    sensor = GNSS(s, np.random.default_rng(4))
    _still(sensor, 5000.0, dt=0.5)
    frac = sensor.stats["dropped"] / (sensor.stats["dropped"] + sensor.stats["samples"])
    assert 0.05 < frac < 0.14, frac


def test_sensors_deterministic_and_reset():
    def run(suite):
        return [(m.kind, m.stamp, tuple(m.value)) for m in _still(suite, 5.0)]

    a = SensorSuite.from_settings(np.random.default_rng(7))
    b = SensorSuite.from_settings(np.random.default_rng(7))
    ra = run(a)
    assert ra == run(b)
    assert ra != run(SensorSuite.from_settings(np.random.default_rng(8)))
    a.reset()
    assert run(a) == ra


# --- EKF ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def params():
    from pathlib import Path
    return FossenParams.from_yaml(Path(__file__).resolve().parents[1] / "models/roboat/params.yaml")


def _simulate(params, seed, t_end=T_RUN, gnss=None, psi0=3.0):
    """Truth + sensors + EKF; returns dict of arrays sampled at the EKF rate."""
    rng = np.random.default_rng(seed)
    r_truth, r_sens, r_init = rng.spawn(3)
    suite = SensorSuite.from_settings(r_sens, gnss=gnss)
    ekf = EKF(params, EKFSettings())
    x = np.array([0.0, 0.0, psi0, 0.5, 0.0, 0.0])
    P0 = np.diag([0.5, 0.5, 0.1, 0.1, 0.1, 0.05]) ** 2
    ekf.reset(x + r_init.multivariate_normal(np.zeros(6), P0), P0, t0=0.0)
    force_std = np.array([params.m11, params.m22, params.m33]) * ACCEL_NOISE / math.sqrt(DT_PHYS)
    u = u_prev = np.zeros(4)
    buf, rows = [], {"t": [], "x": [], "xh": [], "P": [], "nees": []}
    for k in range(int(round(t_end / DT_PHYS)) + 1):
        t = k * DT_PHYS
        if k % 200 == 0:  # new random thrust every 4 s, held (zero-order hold, known to the EKF)
            u = np.clip(r_truth.normal(0.0, 6.0, 4), params.thrust_min, params.thrust_max)
        buf += suite.sample(t, x[:3], x[3:])
        if k % NAV_EVERY == 0:
            eta, nu, P = ekf.step(t, buf, u_prev)
            buf = []
            for key, val in (("t", t), ("x", x.copy()), ("xh", np.r_[eta, nu]), ("P", P),
                             ("nees", nees(x, np.r_[eta, nu], P))):
                rows[key].append(val)
        u_prev = u
        x = rk4_step(x, u, params, DT_PHYS, d=force_std * r_truth.standard_normal(3))
        x[2] = wrap_angle(x[2])
    out = {k: np.array(v) for k, v in rows.items()}
    out["ekf"] = ekf
    return out


@pytest.fixture(scope="module")
def run(params):
    # phase 0.07 s: the GNSS clock is offset from the EKF's 10 Hz, so each fix (0.05 s latency)
    # arrives after the filter has passed its stamp and goes through rollback and replay
    return _simulate(params, seed=1, gnss=GNSSSettings(dropouts=(DROPOUT,), phase=0.07))


def test_ekf_nees_consistent(run):
    """Average NEES over 200 s (10 Hz, 2001 samples, 6 states) within [0.5, 1.5] x 6.

    Why the band and not the chi-square interval of N * 6 DOF: consecutive NEES samples are
    strongly correlated (the estimation errors decorrelate over seconds: GNSS bias 60 s,
    velocity time constants ~2 s), so the effective number of independent samples is far
    below 2001 and the chi-square interval (5.78, 6.22) would be far too narrow. The band
    still catches the usual tuning errors (Q off by 2x shows as NEES ~ 3 or ~ 12).
    """
    n = 6
    avg = float(run["nees"].mean())
    print(f"average NEES {avg:.2f} (dim {n})")
    assert 0.5 * n <= avg <= 1.5 * n, avg
    e = run["x"] - run["xh"]
    e[:, 2] = wrap_angle(e[:, 2])
    sd = np.sqrt(np.einsum("kii->ki", run["P"]))
    per_state = ((e / sd) ** 2).mean(axis=0)
    print("normalised error squared per state", np.round(per_state, 2))
    assert np.all(per_state > 0.3) and np.all(per_state < 2.0), per_state
    # the heading crossed +-pi during the run and the estimate followed it
    psi = run["x"][:, 2]
    assert (psi > 3.0).any() and (psi < -3.0).any()
    assert np.abs(e[:, 2]).max() < 0.05
    assert run["ekf"].stats["too_old"] == 0 and run["ekf"].stats["replayed"] > 1000


def test_gnss_dropout_covariance_grows_error_within_3_sigma(run):
    t = run["t"]
    inside = (t >= DROPOUT[0] + 0.1) & (t < DROPOUT[1])  # last fix before t0 arrives by t0 + 0.1
    Ppos = run["P"][:, 0, 0] + run["P"][:, 1, 1]
    # Grows over the dropout, though not strictly at every step: compass and gyro updates
    # still shrink the heading variance, and through the position-heading cross-covariance
    # that takes a little off the position variance at times (a few % over a second).
    per_second = Ppos[inside][::10]
    assert np.all(per_second[1:] > 0.9 * per_second[:-1]), per_second
    assert per_second[-1] > 20 * per_second[0], per_second
    assert Ppos[inside][-1] > 5 * Ppos[(t > 90.0) & (t < DROPOUT[0])].mean()
    e = run["x"][:, :2] - run["xh"][:, :2]
    sd = np.sqrt(np.stack([run["P"][:, 0, 0], run["P"][:, 1, 1]], axis=1))
    assert np.all(np.abs(e[inside]) <= 3 * sd[inside])
    after = (t > DROPOUT[1] + 2.0) & (t < DROPOUT[1] + 10.0)
    assert Ppos[after].max() < 0.5 * Ppos[inside][-1]  # recovers once fixes return


def test_heading_innovation_wraps(params):
    ekf = EKF(params, EKFSettings())
    ekf.reset(np.array([0, 0, math.pi - 0.01, 0, 0, 0]), np.diag([1, 1, 0.01, 1, 1, 1]))
    ekf.update_heading(-math.pi + 0.01, stamp=0.0)
    y, _ = ekf.last_innovation["heading"]
    assert y[0] == pytest.approx(0.02)
    psi = ekf.estimate()[0][2]
    assert abs(wrap_angle(psi - math.pi)) < 0.01 and -math.pi < psi <= math.pi


def test_delayed_gnss_equals_in_order_fusion(params):
    """Rollback and replay: a fix that arrives late gives the same estimate as the fix fused
    at its stamp in order."""
    x0 = np.array([0, 0, 0.2, 0.8, 0.1, 0.05])
    u = np.array([5.0, 3.0, 1.0, -1.0])
    gyro = [Measurement("gyro", 0.1 * k, np.array([0.05])) for k in range(1, 11)]
    fix = Measurement("gnss", 0.42, np.array([0.4, 0.1]))
    late, inorder = EKF(params), EKF(params)
    for e in (late, inorder):
        e.reset(x0, np.eye(6) * 0.1)
    late.step(1.0, gyro, u)
    late.step(1.0, [fix], u)
    inorder.step(1.0, sorted(gyro + [fix], key=lambda m: m.stamp), u)
    for a, b in zip(late.estimate(), inorder.estimate()):
        # equal up to the different splitting of the prediction steps (RK4 + 3rd-order Phi)
        np.testing.assert_allclose(a, b, rtol=1e-3, atol=1e-6)
    assert late.stats["replayed"] == 1
    assert not late.update_gnss([0, 0], stamp=-5.0) and late.stats["too_old"] == 1


def test_disturbance_state_estimates_a_constant_force(params):
    """With the disturbance states on, a constant unknown surge force (e.g. a current) is
    recovered from GNSS and the filter's velocity stays unbiased."""
    d_true = np.array([1.5, -0.8, 0.0])  # N, N, N m
    rng = np.random.default_rng(3)
    suite = SensorSuite.from_settings(rng)
    ekf = EKF(params, EKFSettings(estimate_disturbance=True))
    x = np.zeros(6)
    ekf.reset(x, np.eye(6) * 0.01)
    u = np.array([4.0, 4.0, 0.0, 0.0])
    buf = []
    for k in range(int(60.0 / DT_PHYS) + 1):
        t = k * DT_PHYS
        buf += suite.sample(t, x[:3], x[3:])
        if k % NAV_EVERY == 0:
            ekf.step(t, buf, u)
            buf = []
        x = rk4_step(x, u, params, DT_PHYS, d=d_true)
    np.testing.assert_allclose(ekf.disturbance()[:2], d_true[:2], atol=0.3)


def _reference_predict(x, P, u, h, p, s):
    """One prediction sub-step written out with numpy (the module docstring's equations):
    the reference for the compiled kernel."""
    from controllers.fossen import rk4_step, wrap_angle

    n = x.size
    F = np.zeros((n, n))
    psi, uu, v, r = x[2], x[3], x[4], x[5]
    c, sn = math.cos(psi), math.sin(psi)
    F[0, 2:5] = [-sn * uu - c * v, c, -sn]
    F[1, 2:5] = [c * uu - sn * v, sn, c]
    F[2, 5] = 1.0
    F[3, 3:6] = [-p.Xu / p.m11, p.m22 * r / p.m11, p.m22 * v / p.m11]
    F[4, 3:6] = [-p.m11 * r / p.m22, -p.Yv / p.m22, -p.m11 * uu / p.m22]
    F[5, 3:6] = [-(p.m22 - p.m11) * v / p.m33, -(p.m22 - p.m11) * uu / p.m33, -p.Nr / p.m33]
    k, d = 6, None
    if s.estimate_disturbance:
        F[3:6, 6:9] = np.diag(1.0 / np.array([p.m11, p.m22, p.m33]))
        d, k = x[6:9], 9
    k += s.estimate_gyro_bias
    qc = np.concatenate([np.square(s.kinematic_noise), np.square(s.accel_noise),
                         np.square(s.disturbance_rw) if s.estimate_disturbance else [],
                         [s.gyro_bias_rw ** 2] if s.estimate_gyro_bias else [],
                         [s.gnss_bias_rw ** 2] * 2 if s.estimate_gnss_bias else []])
    if s.estimate_gnss_bias:
        F[k:k + 2, k:k + 2] = -np.eye(2) / s.gnss_bias_tau
    Fh = F * h
    Phi = np.eye(n) + Fh + Fh @ Fh / 2 + Fh @ Fh @ Fh / 6
    P1 = Phi @ P @ Phi.T + 0.5 * h * (np.diag(qc) + Phi @ np.diag(qc) @ Phi.T)
    x1 = x.copy()
    x1[:6] = rk4_step(x[:6], u, p, h, d=d)
    x1[2] = wrap_angle(x1[2])
    if s.estimate_gnss_bias:
        x1[k:k + 2] *= math.exp(-h / s.gnss_bias_tau)
    return x1, 0.5 * (P1 + P1.T)


@pytest.mark.parametrize("opts", [{"estimate_gyro_bias": False}, {}, {"estimate_disturbance": True}])
def test_compiled_kernels_match_the_equations(opts):
    """The compiled prediction and update (controllers.navigation_kernels) against the
    equations written out with numpy: to 1e-12 relative over 300 random states,
    covariances, thrusts and readings (GNSS, heading, gyro, given and default R), the gate
    rejecting the far-off readings and leaving x and P as they were."""
    from controllers.fossen import FossenParams, wrap_angle
    from controllers.navigation import EKF, EKFSettings
    from controllers.protocol import Measurement

    params = FossenParams.from_yaml(ROOT / "models" / "roboat" / "params.yaml")
    settings = EKFSettings(gate_chi2=9.0, **opts)
    rng = np.random.default_rng(11)
    f = EKF(params, settings)
    n_gated = 0
    for k in range(300):
        x0 = rng.normal(0, 1, f.n)
        x0[2] = wrap_angle(x0[2] * 3)
        A = rng.normal(0, 0.05, (f.n, f.n))
        P0 = A @ A.T + 0.01 * np.eye(f.n)
        u = rng.uniform(-20, 20, 4)
        h = rng.uniform(1e-3, 0.05)
        f.reset(x0, P0, 0.0)
        f._predict_once(u, h)
        x_ref, P_ref = _reference_predict(x0, P0, u, h, params, settings)
        np.testing.assert_allclose(f.x, x_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f.P, P_ref, rtol=1e-12, atol=1e-14)

        f.reset(x0, P0, 0.0)
        kind = ("heading", "gyro", "gnss")[k % 3]
        m_dim = 2 if kind == "gnss" else 1
        val = rng.normal(0, 0.05, m_dim) + x0[[0, 1] if kind == "gnss" else [2 if kind == "heading" else 5]]
        if k % 7 == 0:
            val = val + 3.0   # far off: gated
        R = None if k % 2 else np.diag(rng.uniform(1e-4, 1e-2, m_dim))
        m = Measurement(kind, 0.0, val, R)
        H, y, Rm = f._H_and_residual(m)
        S = H @ P0 @ H.T + Rm
        nis = float(y @ np.linalg.solve(S, y))
        ok = f._update_now(m)
        assert ok == (nis <= 9.0)
        np.testing.assert_allclose(f.last_innovation[kind][1], S, rtol=1e-12)
        if not ok:
            n_gated += 1
            np.testing.assert_array_equal(f.x, x0)
            np.testing.assert_array_equal(f.P, P0)
            continue
        K = np.linalg.solve(S, (P0 @ H.T).T).T
        x_ref = x0 + K @ y
        x_ref[2] = wrap_angle(x_ref[2])
        IKH = np.eye(f.n) - K @ H
        P_ref = IKH @ P0 @ IKH.T + K @ Rm @ K.T
        np.testing.assert_allclose(f.x, x_ref, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(f.P, 0.5 * (P_ref + P_ref.T), rtol=1e-10, atol=1e-14)
    assert 0 < n_gated < 300


@pytest.mark.parametrize("T, rate", [(0.15, math.inf), (0.0, 10.0), (0.15, 100.0)])
def test_ekf_thruster_lag_predicts_the_lagged_thrust(params, T, rate):
    """With ``thrust_time_constant`` / ``thrust_rate_limit`` the filter predicts with the
    commanded thrust through a first-order lag and a slew limit: after a step command its
    mean follows the design model driven by that lagged thrust (integrated here on a 1 ms
    grid), to 2 mm in 3 s, and not the design model driven by the step (>= 3 cm off)."""
    u_cmd = np.array([12.0, 12.0, 3.0, -3.0])   # N: surge and a turn
    x0 = np.zeros(6)

    def lagged(t_end, h=1e-3):
        x, ua = x0.copy(), np.zeros(4)
        for _ in range(int(round(t_end / h))):
            ub = u_cmd + (ua - u_cmd) * math.exp(-h / T) if T > 0 else u_cmd.copy()
            ub = ua + np.clip(ub - ua, -rate * h, rate * h)
            x = rk4_step(x, 0.5 * (ua + ub), params, h)
            ua = ub
        return x

    ekf = EKF(params, EKFSettings(thrust_time_constant=T, thrust_rate_limit=rate))
    plain = EKF(params)
    for e in (ekf, plain):
        e.reset(x0, np.eye(6) * 1e-4)
        for k in range(1, 31):                       # 0.1 s calls, as the navigator's batches
            e.step(0.1 * k, [], u_cmd)
    ref = lagged(3.0)
    assert np.linalg.norm(ekf.x[:2] - ref[:2]) < 2e-3
    assert abs(wrap_angle(ekf.x[2] - ref[2])) < 2e-3
    assert np.linalg.norm(plain.x[:2] - ref[:2]) > 3e-2
    # a late fix is fused by replay with the lagged thrust it recorded: as in order
    fix = Measurement("gnss", 2.42, ref[:2] + 0.05)
    late, inorder = (EKF(params, EKFSettings(thrust_time_constant=T, thrust_rate_limit=rate)) for _ in range(2))
    for e in (late, inorder):
        e.reset(x0, np.eye(6) * 0.1)
        for k in range(1, 25):
            e.step(0.1 * k, [], u_cmd)
    late.step(2.5, [], u_cmd)
    late.step(2.5, [fix], u_cmd)
    inorder.step(2.5, [fix], u_cmd)
    assert late.stats["replayed"] == 1
    (ea, na, Pa), (eb, nb, Pb) = late.estimate(), inorder.estimate()
    np.testing.assert_allclose(np.r_[ea, na], np.r_[eb, nb], atol=1e-4)
    # the covariance to 2 % (or 1e-3 of its largest entry): the replay splits its steps
    # elsewhere, so the Jacobians differ
    np.testing.assert_allclose(Pa, Pb, rtol=2e-2, atol=1e-3 * np.abs(Pb).max())
    with pytest.raises(ValueError, match="thrust_time_constant"):
        EKFSettings(thrust_time_constant=-0.1)
    with pytest.raises(ValueError, match="thrust_rate_limit"):
        EKFSettings(thrust_rate_limit=0.0)
