"""testbed reproduce: the statistics, verdicts and the replicate plan (no runs)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from testbed.reports import reproduce as R


def _kpis(**per_vessel):
    return {"vessels": {v: dict(zip(R.KPI_NAMES, vals)) for v, vals in per_vessel.items()}}


def test_statistics_known_answers():
    rows = [("A", "B", "v", "control_rmse", 4.0, 1.0), ("A", "B", "v", "thrust_change", 1.0, 4.0),
            ("A", "B", "v", "heading_rmse", 2.0, 2.0)]
    st = R.statistics(rows, {k: 0.0 for k in R.KPI_NAMES})
    assert st["mean"] == pytest.approx(100 * (4 + 0.25 + 1) / 3)
    assert st["geomean"] == pytest.approx(100.0)               # 4 and 1/4 cancel
    assert st["median"] == pytest.approx(100.0)
    # a floor of 2 on control_rmse's baseline: 4 / 2 instead of 4 / 1
    fl = {k: 0.0 for k in R.KPI_NAMES} | {"control_rmse": 2.0}
    assert R.statistics(rows, fl)["floored"] == pytest.approx(100 * (2 + 0.25 + 1) / 3)


def test_comparison_pairs_within_replicates_and_leaves_out_zero_baselines():
    by_seed = {
        0: {"S2": _kpis(leader=[0.0, 0.1, 0.1, 10.0, 1.0]), "S1": _kpis(leader=[0.0, 0.2, 0.1, 20.0, 4.0])},
        1: {"S2": _kpis(leader=[0.0, 0.1, 0.1, 10.0, 1.0]), "S1": _kpis(leader=[0.0, 0.1, 0.1, 10.0, 1.0])},
    }
    c = R.comparison(by_seed, [("S2", "S1")])
    assert c["skipped"] == ["S2/S1 leader guidance_rmse"]
    assert c["per_seed"][0]["mean"] == pytest.approx(100 * (0.5 + 1 + 0.5 + 0.25) / 4)
    assert c["per_seed"][1]["mean"] == pytest.approx(100.0)
    m, lo, hi = c["summary"]["mean"]
    assert m == pytest.approx((56.25 + 100) / 2) and lo < m < hi


def test_interval_and_verdict():
    m, lo, hi = R.interval([80.0, 90.0, 85.0, 88.0, 82.0])
    assert lo < m < hi < 100 and R.verdict(lo, hi) == "holds"
    assert R.verdict(101.0, 120.0) == "does not hold"
    assert R.verdict(90.0, 110.0) == "inconclusive"
    assert R.verdict(math.nan, math.nan) == "not run"
    assert R.interval([70.0]) == (70.0, 70.0, 70.0)


def test_draws_ordering():
    tuned = {"nmpc": {"draws": [{"J_nominal": 0.5, "J_field": 1.2}, {"J_nominal": 0.7, "J_field": 0.9}]},
             "pi": {"draws": [{"J_nominal": 0.6, "J_field": 1.0}]}}
    assert R.draws_ordering(tuned, "nominal", "nmpc", "pi") == pytest.approx(0.5)
    assert R.draws_ordering(tuned, "field", "nmpc", "pi") == pytest.approx(0.5)
    assert R.draws_ordering(tuned, "nominal", "nmpc", "pi", top=1) == pytest.approx(1.0)
    assert R.draws_ordering(tuned, "nominal", "flmpc", "pi") is None


def test_replicate_plan(tmp_path):
    study, index, missing = R.plan_runs(tmp_path, ["S1", "E3"], 3, 30.0, tmp_path / "no_tuned")
    assert set(missing) == {"pi", "flmpc"}                     # no tuned files there: hand-set
    assert {(t, v) for t, v, _ in index} == {("S1", "hand-set"), ("S1", "tuned"), ("E3", "hand-set"),
                                              ("E3", "tuned"), ("E3", "hand-set+lag")}
    st = yaml.safe_load(study.read_text())
    assert st["design"] == {"kind": "cases"} and len(st["scenarios"]) == 5 * 3

    def scenario(t, v, s):
        return yaml.safe_load((tmp_path / "scenarios" / f"{index[(t, v, s)][0]}.yaml").read_text())

    s0, s1, s2 = (scenario("S1", "hand-set", s) for s in range(3))
    assert s0["seed"] == 0 and s1["seed"] == 1
    assert s0["vessels"][0]["initial"] == {"x": 20.0, "y": 10.0, "psi": 1.5707963267948966}   # Table II
    d1 = np.array([s1["vessels"][0]["initial"][k] for k in ("x", "y", "psi")]) - [20.0, 10.0, 1.5707963267948966]
    assert np.all(np.abs(d1) <= R.JITTER) and np.any(d1 != 0)
    assert s1["vessels"][0]["initial"] != s2["vessels"][0]["initial"]
    # the same jitter at the same replicate in every test (pairs stay paired)
    assert scenario("E3", "hand-set", 1)["vessels"][0]["initial"] == s1["vessels"][0]["initial"]
    lag = scenario("E3", "hand-set+lag", 0)
    assert all(v["controller"]["settings"]["allocation"]["lag_time_constant"] == 0.15 for v in lag["vessels"])
    assert s0["timing"]["duration"] == 30.0 and s0["timing"]["kpi_warmup"] == 10.0
