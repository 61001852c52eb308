"""System identification (issue 9): excitation, log input, LS + output error, intervals,
bad input, and the scenario's design_model field.

Tolerances (stated with each assert): nominal 300 s recovery within 1 % (the acceptance;
measured: LS <= 0.06 %, output error <= 1e-4 %); a noisy coverage check on 4 seeds (the
study does 20). Runtime ~60-80 s on 2 cores.
"""

import json
import re
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from typer.testing import CliRunner

from testbed.cli import app
from testbed.identify.fit import BASE, IdentifyError, IdLog, Model, identify, load_log
from testbed.identify.study import excitation_log, sensor_noise

TRUE = np.array([12.982, 23.318, 1.273, 6.012, 7.112, 0.771])   # Table I
runner = CliRunner()


def _cli(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def nominal_run():
    """A 300 s default multisine (seed 5) on the nominal plant: (log, replay rows)."""
    return excitation_log(5, 300.0)


# ----------------------------------------------------------------------------- excitation
@pytest.mark.parametrize("kind", ["multisine", "prbs"])
def test_excitation_within_limits_seeded_and_exciting(kind):
    from testbed.identify.excitation import DEFAULT_AMPLITUDE, excitation
    from testbed.plant.vessel_model import VesselParams
    from controllers.fossen import FossenParams

    vp = VesselParams.load()
    t, u = excitation(kind, 300.0, seed=3)
    assert u.shape == (3000, 4) and np.allclose(np.diff(t), 0.1)
    assert u.min() >= vp.thrust_min and u.max() <= vp.thrust_max
    assert np.abs(u).max() == pytest.approx(DEFAULT_AMPLITUDE[kind] * vp.thrust_max, rel=1e-9)
    t2, u2 = excitation(kind, 300.0, seed=3)
    np.testing.assert_array_equal(u, u2)                       # seeded: same seed, same signal
    assert np.abs(excitation(kind, 300.0, seed=4)[1] - u).max() > 1.0
    tau = u @ FossenParams.from_mapping(vp.design_mapping()).B.T
    assert (tau.std(axis=0) > [0.5, 0.2, 0.05]).all()          # surge, sway and yaw all excited
    c = np.corrcoef(tau.T)
    assert np.abs(c[np.triu_indices(3, 1)]).max() < 0.1         # independently
    # amplitude option scales, and stays inside the limits
    _, u3 = excitation(kind, 300.0, seed=3, amplitude=1.0)
    assert np.abs(u3).max() <= vp.thrust_max + 1e-9


def test_excite_cli_and_bad_options(tmp_path):
    out = tmp_path / "ex.csv"
    res = _cli("excite", "--out", out, "--duration", 60, "--kind", "prbs", "--seed", 2)
    assert res.exit_code == 0, res.output
    from testbed.sim.replay import read_thrust_csv

    t, u = read_thrust_csv(out)
    assert len(t) == 600 and np.abs(u).max() <= 20.0
    for args, needle in ((["--kind", "chirp"], "--kind"), (["--amplitude", "1.5"], "--amplitude"),
                         (["--band", "0.5,0.1"], "--band")):
        bad = tmp_path / "bad.csv"
        res = _cli("excite", "--out", bad, *args)
        assert res.exit_code == 2 and needle in res.stderr and not bad.exists()


def test_steps_excitation_is_piecewise_constant_seeded_and_within_limits():
    from testbed.identify.excitation import excitation
    from testbed.plant.vessel_model import VesselParams

    vp = VesselParams.load()
    t, u = excitation("steps", 300.0, seed=3, clock=2.0)
    assert u.shape == (3000, 4) and np.abs(u).max() == pytest.approx(0.5 * vp.thrust_max, rel=1e-9)
    changes = np.flatnonzero(np.any(np.diff(u, axis=0) != 0, axis=1)) + 1
    np.testing.assert_allclose(t[changes] % 2.0, 0.0, atol=1e-9)          # a new level every 2 s only
    assert len(changes) == 149
    np.testing.assert_array_equal(u, excitation("steps", 300.0, seed=3, clock=2.0)[1])
    assert np.abs(np.corrcoef(u.T)[np.triu_indices(4, 1)]).max() < 0.3   # independent thrusters


# ----------------------------------------------------------------------------- recovery
@pytest.mark.parametrize("dt, amplitude, seed", [(0.05, 10.0, 0), (0.1, 10.0, 1)])
def test_default_identify_recovers_table_one_from_a_step_log(tmp_path, dt, amplitude, seed):
    """Acceptance: `testbed identify` with default options recovers the six Table I
    parameters within 1 % from a 300 s piecewise-constant thrust log (each thruster a new
    level uniform in +-10 N every 2 s, drawn here) on the nominal plant, positions only (a
    CSV t,x,y,psi,u1..u4), at 20 and 10 Hz. The hull spins at up to 12 rad/s; the LS alone
    is off by 1.1-5.7 % on such logs (docs/identification.md: 37 % with +-20 N), the output
    error from it is exact."""
    rng = np.random.default_rng(seed)
    levels = rng.uniform(-amplitude, amplitude, size=(150, 4))
    thrust = tmp_path / "steps.csv"
    thrust.write_text("t,u1,u2,u3,u4\n" + "".join(f"{2.0 * k:g}," + ",".join(repr(float(v)) for v in row) + "\n"
                                                  for k, row in enumerate(levels)))
    state = tmp_path / "state.csv"
    res = _cli("replay", "--thrust", thrust, "--duration", 300, "--dt", dt, "--with-thrust", "--out", state)
    assert res.exit_code == 0, res.stderr
    lines = state.read_text().splitlines()
    cols = lines[0].split(",")
    keep = [cols.index(c) for c in ("t", "x", "y", "psi", "u1", "u2", "u3", "u4")]
    log = tmp_path / "positions_only.csv"
    log.write_text("\n".join(",".join(row.split(",")[i] for i in keep) for row in lines) + "\n")
    out = tmp_path / "fit"
    res = _cli("identify", log, "--out", out)
    assert res.exit_code == 0, res.stderr
    p = json.loads((out / "params.json").read_text())
    err = {k: p[k] / t - 1 for k, t in zip(BASE, TRUE)}
    assert max(abs(e) for e in err.values()) < 0.01, err
    est = json.loads((out / "estimate.json").read_text())
    assert est["settings"]["output_error"] is True                 # the default is the output error


def test_nominal_300s_recovers_table_one_within_one_percent(nominal_run):
    log, _ = nominal_run
    res = identify(log, output_error=True, bootstrap=50)
    err_ls = np.abs(res.ls.theta / TRUE - 1)
    err_oe = np.abs(res.oe.theta / TRUE - 1)
    assert err_ls.max() < 0.01, err_ls        # acceptance: 1 % (measured ~0.05 %)
    assert err_ls.max() < 0.002, err_ls       # what the differentiator achieves
    assert err_oe.max() < 1e-4, err_oe        # output error: the plant is the model
    assert res.params().keys() == set(BASE)
    # the held-back 30 %: the fitted model reproduces the plant
    assert res.validation["reinitialised"]["rmse_position_m"] < 1e-3
    assert res.validation["free_run"]["fit_percent"]["psi"] > 99.9


def test_options_quadratic_and_thrust_gain_on_nominal(nominal_run):
    log, _ = nominal_run
    res = identify(log, options=("quadratic", "thrust-gain"), output_error=True, bootstrap=0)
    p = res.params()
    assert set(p) == set(BASE) | {"Xuu", "Yvv", "Nrr", "k1", "k2", "k3", "k4"}
    assert sum(p[k] for k in ("k1", "k2", "k3", "k4")) == pytest.approx(4.0, abs=1e-6)
    for k in BASE:
        assert p[k] == pytest.approx(dict(zip(BASE, TRUE))[k], rel=2e-3)
    for k in ("k1", "k2", "k3", "k4"):
        assert p[k] == pytest.approx(1.0, abs=2e-3)
    for k in ("Xuu", "Yvv", "Nrr"):                          # the nominal plant has none
        assert p[k] < 0.05 * Model.make(("quadratic",)).nominal[k]


def _noisy_case(seed):
    log, rows = excitation_log(seed, 300.0)
    eta = sensor_noise(rows[:len(log.t)], np.random.default_rng(10_000 + seed))
    res = identify(IdLog(log.t, eta, log.thrust, None, "noisy"), output_error=True, bootstrap=0)
    return res.oe.theta, res.oe.sd, res.ls.theta


def test_noisy_output_error_intervals_cover(tmp_path):
    seeds = [21, 22, 23, 24]          # not the study's seeds 1-20
    with ProcessPoolExecutor(2) as pool:
        out = list(pool.map(_noisy_case, seeds))
    theta = np.array([o[0] for o in out])
    sd = np.array([o[1] for o in out])
    z = (theta - TRUE) / sd
    covered = (np.abs(z) <= 1.96).sum(axis=0)
    assert (covered >= 3).all(), z                  # 95 % intervals: at least 3 of 4 per parameter
    assert 0.3 < (z ** 2).mean() < 2.5, z           # calibrated: mean z^2 ~ 1 over 24 values
    assert (np.abs(theta / TRUE - 1) < 0.01).all()  # and within 1 % with RTK + compass noise
    ls = np.array([o[2] for o in out])
    assert np.abs(ls / TRUE - 1).max() > 0.02       # the LS is biased by the noise (errors in variables)


# ----------------------------------------------------------------------------- input paths
def test_csv_and_mcap_logs_give_the_same_data_and_estimate(tmp_path, nominal_run):
    from testbed.sim.replay import write_state_csv, write_state_mcap

    log, rows = nominal_run
    n = len(log.t)
    csv_path, mcap_path = tmp_path / "log.csv", tmp_path / "log.mcap"
    write_state_csv(rows[:n], csv_path, log.thrust)
    write_state_mcap(rows, np.vstack([log.thrust, log.thrust[-1:]]), mcap_path)
    a = load_log(csv_path)
    b = load_log(mcap_path)
    assert b.vessel == "roboat" and "only one" in b.note
    np.testing.assert_allclose(a.t, b.t[:len(a.t)])
    np.testing.assert_allclose(a.eta, b.eta[:len(a.t)], atol=1e-12)
    np.testing.assert_allclose(a.thrust, b.thrust[:len(a.t)], atol=1e-12)
    ra = identify(a, output_error=False, bootstrap=0)
    rb = identify(b, output_error=False, bootstrap=0)
    np.testing.assert_allclose(ra.ls.theta, rb.ls.theta, rtol=1e-3)
    assert np.abs(ra.ls.theta / TRUE - 1).max() < 0.01


def test_mcap_with_several_vessels_and_the_cli(tmp_path, nominal_run):
    from testbed.logs.run_log import RunLog

    log, rows = nominal_run
    path = tmp_path / "two.mcap"
    with RunLog(path, metadata={"scenario": "test"}) as rl:
        for k in range(1200):
            st = {n: {"eta": rows[k, 1:4] + off, "nu": rows[k, 4:7], "u": log.thrust[k - 1] if k else np.zeros(4)}
                  for n, off in (("alpha", 0.0), ("bravo", np.array([5.0, -3.0, 0.0])))}
            rl.log_step(float(rows[k, 0]), st)
    assert load_log(path).vessel == "alpha" and "first of alpha, bravo" in load_log(path).note
    out = tmp_path / "fit"
    res = _cli("identify", path, "--vessel", "bravo", "--out", out, "--bootstrap", 20)
    assert res.exit_code == 0, res.output + res.stderr
    assert "bravo" in res.output
    p = json.loads((out / "params.json").read_text())
    assert list(p) == list(BASE)
    assert all(abs(p[k] / t - 1) < 0.01 for k, t in zip(BASE, TRUE))
    text = (out / "report.md").read_text()
    assert "95 % interval" in text and "heldback_fit.png" in text and (out / "heldback_fit.png").is_file()
    est = json.loads((out / "estimate.json").read_text())
    assert est["log"]["vessel"] == "bravo" and est["heldback"]["free_run"]["fit_percent"]["x"] > 90
    res = _cli("identify", path, "--vessel", "charlie", "--out", tmp_path / "no")
    assert res.exit_code == 2 and "charlie" in res.stderr and "alpha, bravo" in res.stderr
    assert not (tmp_path / "no").exists()


# ----------------------------------------------------------------------------- bad input
def _write_csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    return path


@pytest.mark.parametrize("case, needle", [
    ("no_thrust", "missing thrust column(s) u1,u2,u3,u4"),
    ("few", "fewer than the 6 parameters"),
    ("time", "column t"),
    ("few_for_window", "samples, fewer than the"),
    ("mcap_no_thrust", "no thrust for vessel 'roboat'"),
    ("not_a_file", "no such file"),
])
def test_bad_input_exit_2_names_what_is_missing_and_writes_nothing(tmp_path, nominal_run, case, needle):
    log, rows = nominal_run
    full = [list(rows[k, :4]) + list(log.thrust[k]) for k in range(300)]
    hdr = ("t", "x", "y", "psi", "u1", "u2", "u3", "u4")
    if case == "no_thrust":
        path = _write_csv(tmp_path / "log.csv", hdr[:4], [r[:4] for r in full])
    elif case == "few":
        path = _write_csv(tmp_path / "log.csv", hdr, full[:4])
    elif case == "time":
        bad = [list(r) for r in full]
        bad[10][0] = bad[9][0]
        path = _write_csv(tmp_path / "log.csv", hdr, bad)
    elif case == "few_for_window":
        path = _write_csv(tmp_path / "log.csv", hdr, full[:12])
    elif case == "mcap_no_thrust":
        from testbed.logs.run_log import RunLog

        path = tmp_path / "log.mcap"
        with RunLog(path, metadata={"x": "y"}) as rl:
            for k in range(50):
                rl.log_step(float(rows[k, 0]), {"roboat": {"eta": rows[k, 1:4], "nu": rows[k, 4:7], "u": None}})
    else:
        path = tmp_path / "missing.csv"
    out = tmp_path / "out"
    res = _cli("identify", path, "--out", out)
    assert res.exit_code == 2, (res.output, res.stderr)
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and str(path) in lines[0], res.stderr
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ([path.name] if path.exists() else [])


def test_bad_options_exit_2(tmp_path, nominal_run):
    from testbed.sim.replay import write_state_csv

    log, rows = nominal_run
    path = tmp_path / "log.csv"
    write_state_csv(rows[:600], path, log.thrust[:600])
    for args, needle in ((["--options", "cubic"], "--options"), (["--bootstrap", "-1"], "--bootstrap"),
                         (["--vessel", "x"], "--vessel")):
        res = _cli("identify", path, "--out", tmp_path / "o", *args)
        assert res.exit_code == 2 and needle in res.stderr, res.stderr
        assert not (tmp_path / "o").exists()


def test_fit_needs_excitation():
    t = np.arange(400) * 0.1
    log = IdLog(t, np.zeros((400, 3)), np.zeros((400, 4)), None, "still.csv")
    with pytest.raises(IdentifyError, match="thrust u1..u4 is zero"):
        identify(log, bootstrap=0)


# ----------------------------------------------------------------------------- field effects
def test_field_replay_with_a_subset_of_effects():
    from testbed.sim.replay import replay

    t = np.array([0.0, 5.0])
    u = np.array([[4.0, 4.0, 1.0, 0.0], [2.0, 3.0, 0.0, -1.0]])
    nom = replay(t, u, 10.0, 0.1)
    none = replay(t, u, 10.0, 0.1, plant="field", effects=())
    np.testing.assert_array_equal(nom, none)          # no effect on = the nominal plant, bit for bit
    cur = replay(t, u, 10.0, 0.1, plant="field", effects=("current",))
    thr = replay(t, u, 10.0, 0.1, plant="field", effects=("thrusters",))
    assert np.abs(cur[:, 1:3] - nom[:, 1:3]).max() > 0.2      # 0.05 m/s current over 10 s
    assert np.abs(thr[:, 1:3] - nom[:, 1:3]).max() > 1e-3     # thruster lag
    default = replay(t, u, 10.0, 0.1, plant="field", seed=1)
    alleff = replay(t, u, 10.0, 0.1, plant="field", seed=1, effects=("current", "wind", "thrusters"))
    np.testing.assert_array_equal(default, alleff)     # the default is the whole preset


# ----------------------------------------------------------------------------- design_model
def test_design_model_round_trip_and_bad_keys(tmp_path):
    from controllers.fossen import FossenParams
    from testbed.sim.runner import vessel_params_for
    from testbed.scenario.schema import ScenarioError, load

    fit = {"m11": 13.5, "m22": 22.0, "m33": 1.4, "Xu": 5.5, "Yv": 7.9, "Nr": 0.7}
    pj = tmp_path / "params.json"
    pj.write_text(json.dumps(fit))
    sc, text = load("S3", [f"vessels.leader.design_model={pj}", "vessels.follower1.design_params.m22=25"])
    _, design = vessel_params_for(sc)
    base = FossenParams.from_yaml("models/roboat/params.yaml")
    assert design["leader"] == base.replace(**fit)                 # params.json loaded -> equals it
    assert design["follower1"] == base.replace(m22=25.0)           # others unchanged
    assert design["follower2"] == base
    # relative path in a scenario file: relative to that file
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "fit.json").write_text(json.dumps({"m33": 1.5}))
    y = tmp_path / "my.yaml"
    y.write_text(f"extends: {(load.__globals__['resources'].scenarios_dir() / 'S3.yaml')}\n"
                 "vessels:\n  - {name: leader, design_model: sub/fit.json}\n")
    sc2, text2 = load(str(y))
    assert vessel_params_for(sc2)[1]["leader"] == base.replace(m33=1.5)
    assert str(tmp_path / "sub" / "fit.json") in text2              # stored absolute: reruns find it
    # bad keys / values / files: clear errors naming the field and the file
    for content, needle in (({"m11": 13.0, "Xuu": 2.0}, "key 'Xuu' (quadratic damping"),
                            ({"m11": 13.0, "mass": 2.0}, "unknown key 'mass'"),
                            ({"m11": -1.0}, "m11"), ({"m11": "heavy"}, "must be a finite number")):
        pj.write_text(json.dumps(content))
        with pytest.raises(ScenarioError, match=re.escape(needle)) as exc:
            load("S3", [f"vessels.leader.design_model={pj}"])
        assert "vessels.0.design_model" in str(exc.value) and str(pj) in str(exc.value) and needle in str(exc.value)
    with pytest.raises(ScenarioError, match="no such file"):
        load("S3", [f"vessels.leader.design_model={tmp_path / 'nope.json'}"])
    # without design_model nothing changes
    sc3, _ = load("S3")
    assert all(v.design_model is None for v in sc3.vessels)
    assert vessel_params_for(sc3)[1]["leader"] == base


def test_noisy_log_without_output_error_warns(nominal_run):
    log, rows = nominal_run
    eta = sensor_noise(rows[:len(log.t)], np.random.default_rng(7))
    res = identify(IdLog(log.t, eta, log.thrust, None, "noisy"), output_error=False, bootstrap=0)
    assert res.settings["window_s"] > 0.7                    # the automatic window widened for the noise
    assert "drop --least-squares" in res.settings["warning"]
    assert identify(log, output_error=False, bootstrap=0).settings["warning"] is None
