"""High-fidelity plant components inside the plant and the runner: known answers, the
nominal plant bit for bit with everything off, and the fault scenarios."""

import numpy as np
import pytest

from testbed.plant.canal_map import map_from_dict
from testbed.logs.log_reader import read_run
from testbed.plant.plant import Plant, PlantOptions
from testbed.sim.runner import run_scenario
from testbed.scenario.schema import load
from testbed.plant.thrusters import ThrusterSettings
from testbed.sim.observers import Observer
from testbed.sim.simulation import Simulation


def test_free_hull_drifts_with_a_uniform_current(vessel_params):
    pl = Plant([("a", vessel_params)])
    pl.reset({"a": ((0.0, 0.0, 0.7), (0.0, 0.0, 0.0))})
    vc = np.array([0.3, -0.2])        # m/s NED
    pl.set_current("a", vc)
    pl.advance(60.0)
    eta, nu = pl.vessel_state("a")
    c, s = np.cos(eta[2]), np.sin(eta[2])
    v_ground = np.array([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1]])
    np.testing.assert_allclose(v_ground, vc, atol=1e-6)     # drifts at the current's velocity
    assert abs(nu[2]) < 1e-6


def test_current_is_a_relative_velocity_not_a_force(vessel_params):
    """Sailing with thrust in a current: speed through the water equals the still-water speed."""
    still = Plant([("a", vessel_params)])
    moving = Plant([("a", vessel_params)])
    moving.set_current("a", [0.2, 0.0])
    for p in (still, moving):
        p.set_thrust("a", [4, 4, 0, 0])
        p.advance(60.0)
    (_, n0), (_, n1) = still.vessel_state("a"), moving.vessel_state("a")
    np.testing.assert_allclose(n1[0] - 0.2, n0[0], atol=1e-6)


def test_thruster_lag_asymmetry_and_faults(vessel_params):
    st = ThrusterSettings(time_constant=0.2, rate_limit=1e6, deadband=0.5, reverse_gain=0.7)
    pl = Plant([("a", vessel_params)], options=PlantOptions(thrusters=st))
    pl.set_thrust("a", [10, -10, 0.3, 5])
    pl.advance(0.2)
    f = pl.thrust_actual("a")
    assert f[0] == pytest.approx(10 * (1 - np.exp(-1)), rel=1e-4)          # first-order lag
    assert f[1] == pytest.approx(-0.7 * 10 * (1 - np.exp(-1)), rel=1e-4)   # reverse asymmetry
    assert f[2] == 0.0                                                    # deadband
    pl.advance(3.0)
    np.testing.assert_allclose(pl.thrust_actual("a"), [10, -7, 0, 5], rtol=1e-5)
    pl.set_thruster_fault("a", 1, "dead")
    pl.set_thruster_fault("a", 4, "gain", gain=0.5)
    pl.advance(0.01)
    f = pl.thrust_actual("a")
    assert f[0] == 0.0 and f[3] == pytest.approx(2.5, rel=1e-4)
    pl.set_thruster_fault("a", 2, "stuck")
    pl.set_thrust("a", [0, 10, 0, 0])
    pl.advance(1.0)
    assert pl.thrust_actual("a")[1] == pytest.approx(-7.0, rel=1e-4)     # stuck where it was
    # rate limit
    pl2 = Plant([("a", vessel_params)], options=PlantOptions(thrusters=ThrusterSettings(
        time_constant=0.01, rate_limit=20.0, deadband=0.0)))
    pl2.set_thrust("a", [20, 0, 0, 0])
    pl2.advance(0.5)
    assert pl2.thrust_actual("a")[0] == pytest.approx(10.0, rel=1e-3)      # 20 N/s for 0.5 s


def test_bank_effect_pulls_toward_the_near_quay(vessel_params):
    """Sailing 0.5 m from a quay on its starboard side: the plant's hull gains sway velocity
    toward the quay and a yaw rate turning the bow away (to port), against the same run
    without the bank effect."""
    from testbed.world.disturbances import BankEffect, BankSettings

    cmap = map_from_dict({"name": "quay", "walls": [{"name": "east", "points": [[-50, 0.825], [200, 0.825]]}],
                          "wall_thickness": 0.2})
    bank = BankEffect.from_map(BankSettings(), cmap)
    end = {}
    for on in (False, True):
        pl = Plant([("a", vessel_params)], cmap)
        pl.reset({"a": ((0.0, 0.0, 0.0), (0.8, 0.0, 0.0))})
        pl.set_thrust("a", [0.8 * vessel_params.Xu / 2] * 2 + [0, 0])
        for _ in range(5):
            eta, nu = pl.vessel_state("a")
            pl.set_disturbance("a", bank.wrench(eta, nu, pl.time) if on else np.zeros(3))
            pl.advance(0.1)
        end[on] = pl.vessel_state("a")
    (_, nu_off), (_, nu_on) = end[False], end[True]
    assert abs(nu_off[1]) < 1e-9 and abs(nu_off[2]) < 1e-9
    assert nu_on[1] > 1e-4          # sway toward the quay (starboard)
    assert nu_on[2] < -1e-4         # bow out: yaw to port


SHORT_PI = ["timing.duration=12", "vessels.follower1.local_planner=false",
            "vessels.follower2.local_planner=false"]


def test_every_component_off_is_the_nominal_plant_bit_for_bit(tmp_path):
    off = ["plant.fidelity=field", "plant.wind=false", "plant.current=false", "plant.thrusters=false",
           "plant.sensors=false", "plant.comm=false", "plant.waves=false", "plant.bank=false"]
    a_sc, a_text = load("S4", SHORT_PI)
    b_sc, b_text = load("S4", SHORT_PI + off)
    a = run_scenario(a_sc, a_text, tmp_path / "a")
    b = run_scenario(b_sc, b_text, tmp_path / "b")
    for v in a.traces:
        np.testing.assert_array_equal(a.traces[v]["eta"], b.traces[v]["eta"])
        np.testing.assert_array_equal(a.traces[v]["u"], b.traces[v]["u"])


class _Recording:
    """A controller that records the observation it is given, then lets PI answer."""

    def __init__(self, inner):
        self.inner, self.seen = inner, []
        self.name, self.horizon, self.ts = inner.name, inner.horizon, inner.ts

    def reset(self):
        self.inner.reset()

    def compute(self, obs, ref):
        self.seen.append((float(obs.t), np.array(obs.eta, dtype=float), np.array(obs.nu, dtype=float)))
        return self.inner.compute(obs, ref)


class _Truth(Observer):
    """The true state and the agent's own estimate of one vessel at each control instant."""

    def __init__(self, vessel):
        self.vessel, self.rows = vessel, []

    def on_vessel_control(self, sim, t, name, out, u, solve_s):
        if name == self.vessel:
            eta, nu = sim.vessel_state(name)
            est = out.estimate
            self.rows.append((float(t), eta.copy(), nu.copy(), None if est is None else est.eta.copy()))


def _observed(overrides, vessel="follower1"):
    from controllers.registry import make_controller
    from testbed.sim.build import vessel_params_for

    sc, _ = load("S4", SHORT_PI + overrides)
    ctl = _Recording(make_controller("pi", vessel_params_for(sc)[1][vessel], {}))
    truth = _Truth(vessel)
    sim = Simulation.from_scenario("S4", overrides=SHORT_PI + overrides, controllers={vessel: ctl},
                                   observers=[truth])
    sim.run()
    assert sim.status == "ok"
    return ctl.seen, truth.rows


def test_field_preset_agents_use_estimates():
    """On the field preset the controller is given the agent's EKF estimate, never the true
    state: what it sees equals the estimate the agent reports, differs from the truth by the
    filter's error (RTK GNSS: centimetres), and on the nominal plant it sees the truth."""
    seen, rows = _observed(["plant.fidelity=field"])
    assert len(seen) == len(rows) > 20
    err = []
    for (t_obs, eta_obs, _), (t, eta, _, est) in zip(seen, rows):
        assert t_obs == pytest.approx(t)
        assert est is not None
        np.testing.assert_array_equal(eta_obs, est)            # the controller sees the estimate
        err.append(float(np.hypot(*(eta_obs[:2] - eta[:2]))))
    err = np.array(err)
    assert err[0] == 0.0                                       # the filter starts at the known initial state
    assert np.all(err[1:] > 1e-5), "the controller was given the true position"
    assert np.median(err) < 0.1                                # a working filter, not noise
    seen, rows = _observed([])
    for (_, eta_obs, nu_obs), (_, eta, nu, est) in zip(seen, rows):
        assert est is None
        np.testing.assert_array_equal(eta_obs, eta)            # nominal plant: the truth
        np.testing.assert_array_equal(nu_obs, nu)


@pytest.mark.parametrize("name, overrides, fault_event", [
    ("fault_thruster", ["plant.thruster_faults.0.t=8"], "thruster_fault"),
    ("fault_gnss_dropout", ["plant.sensors.gnss_dropouts=[[8.0, 18.0]]"], "gnss_dropout_start"),
    ("fault_leader_comm", ["plant.comm.sender_outages.leader=[[8.0, 28.0]]"], "messages_stale"),
    ("fault_solver", ["plant.solver_faults.0.t0=8", "plant.solver_faults.0.t1=18"], "solver_fault_start"),
])
def test_fault_scenarios_complete_and_log_fault_and_response(tmp_path, name, overrides, fault_event):
    sc, text = load(name, overrides + ["timing.duration=32", "timing.kpi_warmup=5"])
    res = run_scenario(sc, text, tmp_path / name)
    assert res.status == "ok"
    if name != "fault_gnss_dropout":
        assert res.kpis["vessel_contacts"] == 0
    else:
        # dead reckoning on commanded thrust (the agents' own EKF) in the close start-up
        # formation: a follower may touch the leader; every contact is an event in the log
        assert res.kpis["vessel_contacts"] == sum(e["name"] == "contact_vessel" for e in res.events)
    rec = read_run(tmp_path / name / "run.mcap")
    names = [e.name for e in rec.events]
    assert fault_event in names
    if name == "fault_thruster":     # the vessel is told 0.5 s after the fault (report_delay)
        rep = [e for e in rec.events if e.name == "thruster_report"]
        assert len(rep) == 1 and abs(rep[0].t - 8.5) < 1e-6 and "follower1" in rep[0].message
    if name == "fault_solver":       # the documented fallback is what the log shows
        fb = [e for e in rec.events if e.name == "fallback" and "follower1/nmpc" in e.message
              and "ForcedFailure" in e.message]
        # every control step of the window (8.0 .. 17.5 s) failed and took the documented fallback
        assert len(fb) == 20 and all("shifted_previous" in e.message or "zero_thrust" in e.message for e in fb)
        assert all(8.0 - 1e-6 <= e.t < 18.0 for e in fb)
    if name == "fault_leader_comm":
        assert "messages_restored" in names
    if name == "fault_gnss_dropout":
        start = [e for e in rec.events if e.name == "gnss_dropout_start"][0].message
        end = [e for e in rec.events if e.name == "gnss_dropout_end"][0].message
        s0 = float(start.split("leader ")[1].split(" m")[0])
        s1 = float(end.split("leader ")[1].split(" m")[0])
        assert s1 > 2 * s0          # the EKF's uncertainty grew while dead-reckoning


def test_field_preset_filter_settings_merge_with_a_scenarios_own():
    """The field preset carries its agents' integrity filter (FIELD_INTEGRITY); a scenario
    that sets some EKF or sensor fields keeps the preset's others; false switches it off."""
    from testbed.world.environment import FIELD_INTEGRITY, resolve_plant_spec

    sc, _ = load("S3", ["plant.fidelity=field", "plant.sensors.integrity.gate_chi2=13.8",
                        "plant.sensors.gyro.noise_density=0.0002", "plant.sensors.ekf.gate_chi2=20.0"])
    eff = resolve_plant_spec(sc.plant)["sensors"]
    assert eff["integrity"] == {**FIELD_INTEGRITY, "gate_chi2": 13.8}
    assert eff["ekf"] == {"gate_chi2": 20.0}                   # the control filter: EKFSettings defaults
    assert eff["gyro"] == {"rate_hz": 10.0, "noise_density": 0.0002}
    assert FIELD_INTEGRITY["thrust_time_constant"] == ThrusterSettings().time_constant
    assert FIELD_INTEGRITY["thrust_rate_limit"] == ThrusterSettings().rate_limit
    sim = Simulation.from_scenario("S3", overrides=["plant.fidelity=field", "plant.sensors.integrity=false",
                                                    "outputs.mcap=false"])
    sim.reset()
    assert all(a.navigation.integrity_ekf is None for a in sim.agents.values())
    # true: the field preset's integrity filter on a plant whose sensors a scenario turned on
    sim = Simulation.from_scenario("S3", overrides=["plant.sensors.gnss=rtk", "plant.sensors.integrity=true",
                                                    "outputs.mcap=false"])
    sim.reset()
    ie = [a.navigation.integrity_ekf for a in sim.agents.values()]
    assert all(e is not None and e.settings.thrust_time_constant == 0.15 for e in ie)
    with pytest.raises(Exception, match="plant.sensors.integrity"):
        Simulation.from_scenario("S3", overrides=["plant.fidelity=field", "plant.sensors.integrity=7"]).reset()
    sc, _ = load("S3", [])
    assert "sensors" not in resolve_plant_spec(sc.plant)          # nominal: no sensors at all


def _dropout_stats(overrides):
    """Over a 10 s GNSS dropout (10-20 s) of fault_gnss_dropout, every vessel, each control
    instant: mean position NEES 2 (e / sigma)^2 (sigma^2 = trace P_xy) of the control filter
    and of the integrity filter, and the share of instants at which the control estimate's
    true error is within the planner's own margin."""
    sim = Simulation.from_scenario("fault_gnss_dropout", overrides=[
        "timing.duration=21", "outputs.mcap=false", "plant.sensors.gnss_dropouts=[[10.0, 20.0]]"] + overrides)
    sim.reset()
    n_c, n_i, cover = [], [], []
    while not sim.done:
        truth = sim.states()
        sim.step()
        t = sim.plant.time
        if not 10.5 <= t <= 20.0:
            continue
        for n, out in sim.last_outputs.items():
            p = np.asarray(truth[n][0])[:2]
            est = out.estimate
            e = float(np.hypot(*(est.eta[:2] - p)))
            n_c.append(2.0 * (e / est.position_sigma) ** 2)
            cover.append(e <= est.own_margin)
            ie = sim.agents[n].navigation.integrity_ekf
            if ie is not None:
                eta_i, _, P_i = ie.estimate()
                n_i.append(float(np.sum((eta_i[:2] - p) ** 2) / (P_i[0, 0] + P_i[1, 1]) * 2.0))
    return float(np.mean(n_c)), (float(np.mean(n_i)) if n_i else None), float(np.mean(cover))


def test_field_integrity_filter_is_consistent_in_a_gnss_dropout():
    """Dead reckoning on the field plant. The control filter (the design-model EKF the
    controllers get) is overconfident several times over; the integrity filter (the
    thrusters' lag in its prediction, acceleration noise set by the NEES) is consistent, mean
    NEES below 4 (2 is the dimension; measured over seeds 0-12, 100 s runs: 0.5-4.3, mean
    1.9), and the planner's own margin (offset between the two + k sigma) covers the control
    estimate's true error at nearly every instant (seeds 0-12: 96 %, worst 88 %), where k
    sigma of the control filter alone would not."""
    nees_c, nees_i, cover = _dropout_stats([])
    assert nees_i is not None and nees_i < 4.0, (nees_c, nees_i)
    assert nees_c > 2.5 * nees_i, (nees_c, nees_i)
    assert cover >= 0.9, cover
    _, none, cover_alone = _dropout_stats(["plant.sensors.integrity=false"])
    assert none is None and cover_alone < 0.5, cover_alone
