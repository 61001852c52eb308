"""Formations at scale (issue 18): the scenario schema's route per leader, the scenarios beyond
the paper, the paper's form pinned against the pre-issue baselines, and `testbed campaign`
end to end."""

import json
import re
from pathlib import Path

import pytest
import yaml

from conftest import run_cli
from testbed.scenario.schema import ScenarioError, load

NEW_SCENARIOS = ("fleet5_canal_stop", "fleet10_canal", "fleet5_basin", "fleet10_basin", "formation_change",
                 "fleets_crossing", "late_join")


def test_new_scenarios_are_registered_and_mean_what_they_say():
    sizes = {}
    for name in NEW_SCENARIOS:
        sc, _ = load(name)
        sizes[name] = len(sc.vessels)
        assert sc.guidance.follower.get("spacing") == "safe"
        for lead in sc.leaders:            # every route ends in a stop
            assert not sc.route_of(lead).closed
    assert sizes["fleet10_canal"] == sizes["fleet10_basin"] == 10 and sizes["fleet5_canal_stop"] == 5
    assert {load(n)[0].map.name for n in NEW_SCENARIOS} == {"canal_bridge", "marineterrein"}
    ctrls = {v.controller.name for v in load("fleet5_canal_stop")[0].vessels}
    assert ctrls == {"nmpc", "flmpc", "pi"}                                     # a mix
    fc, _ = load("formation_change")
    assert all(len(v.formation.changes) == 2 for v in fc.vessels if v.role == "follower")
    cr, _ = load("fleets_crossing")
    assert [v.name for v in cr.leaders] == ["alpha", "bravo"]
    assert cr.fleets()["bravo_f1"] == "bravo" and cr.route_of(cr.leaders[1]).waypoints[0] == (78.0, 70.0)


def test_route_per_leader_schema(tmp_path):
    # one route, one leader: as before (the top-level route is the leader's)
    s3, _ = load("S3")
    assert s3.route_of(s3.leader) == s3.route and s3.fleets() == {v.name: "leader" for v in s3.vessels}
    from testbed.scenario.schema import _load_raw, resolve

    raw = _load_raw(resolve("fleets_crossing"))
    cases = [
        (lambda d: d["vessels"][1].pop("leader"), "vessels.1.leader"),                  # which leader?
        (lambda d: d["vessels"][1].update(leader="alpha_f2"), "vessels.1.leader"),      # not a leader
        (lambda d: d["vessels"][3].pop("route"), "vessels.3.route"),                    # leader without route
        (lambda d: d["vessels"][1].update(route={"waypoints": [[0, 0], [1, 1]], "speed": 0.5}), "vessels.1.route"),
        (lambda d: d["vessels"][3]["route"]["waypoints"].__setitem__(1, [5.0, 59.0]), "vessels.3.route.waypoints.1"),
    ]
    for mutate, field in cases:
        d = json.loads(json.dumps(raw))
        mutate(d)
        p = tmp_path / "bad.yaml"
        p.write_text(yaml.safe_dump(d))
        with pytest.raises(ScenarioError, match=re.escape(field)):
            load(str(p))


@pytest.mark.parametrize("name", ["fleet5_canal_stop", "fleets_crossing", "formation_change"])
def test_new_scenarios_short_runs_are_safe(name):
    """The first 25 s of three of the new scenarios (starts, the crossing fleets' approach):
    no contact, separation >= d_safe. The full-length figures are in the issue's notes."""
    import testbed

    ov = ["timing.duration=25", "timing.kpi_warmup=5", "outputs.mcap=false", "outputs.plots=false"]
    if name == "formation_change":     # the change to echelon inside the short run
        ov += ["vessels.f1.formation.changes.0.t=5", "vessels.f2.formation.changes.0.t=5",
               "vessels.f3.formation.changes.0.t=5", "vessels.f4.formation.changes.0.t=5"]
    res = testbed.run(name, overrides=ov)
    k = res.kpis
    assert res.status == "ok" and k["vessel_contacts"] == 0 and k["wall_contacts"] == 0
    assert k["min_separation"] >= k["d_safe"], (k["min_separation"], k["min_separation_pair"])
    assert "time_below_d_safe_s" in k and isinstance(k["fallbacks_by_kind"], dict)


def test_paper_form_reproduces_its_pinned_baselines(tmp_path):
    """S1-S6 with the paper's eq. (14)-(16) and the old fallback chain reproduce the KPIs (and
    positions) of scenarios/regression/paper_form/baselines, within the regression tolerances,
    and to round-off: bit for bit on the CPU that made the baselines (a Xeon), not across CPUs
    (an AMD EPYC: S2, S5 identical, S1, S4, S6 within 1e-11, S3 0.9 mm and 0.12 % in one KPI,
    round-off amplified by the MILP's choices), so here within 1 cm and 1 %. Those were copies
    of the baselines before issue 18 (the new guidance changed nothing in the paper's form);
    issue 14's PI fix and soft allocation regenerated them (set.yaml says which entries and
    why)."""
    from testbed.regression.regress import regress
    from testbed import resources

    d = resources.scenarios_dir() / "regression" / "paper_form"
    rep = regress(set_file=d / "set.yaml", baseline_dir=d / "baselines", out_dir=tmp_path, echo=lambda s: None,
                  render=False)
    verdicts = {r.name: r.verdict for r in rep.results}
    assert verdicts == {n: "pass" for n in ("S1", "S2", "S3", "S4", "S5", "S6")}, verdicts
    for r in rep.results:
        for m in r.rows:
            if not m.advisory and isinstance(m.baseline, float) and isinstance(m.now, float):
                assert abs(m.now - m.baseline) <= 0.01 * max(abs(m.baseline), 1e-3), \
                    (r.name, m.metric, m.baseline, m.now)
        assert r.trace_rows and all(t.max_dev_m <= 0.01 for t in r.trace_rows), \
            (r.name, [vars(t) for t in r.trace_rows])


def test_campaign_end_to_end_and_resumable(tmp_path):
    """A tiny campaign (3 variants of 3-4 vessels, 6-8 s) through the CLI: variants, records,
    Parquet, report with the safety table; a second call runs nothing; a variant file runs
    on its own (the reproducing command)."""
    out = tmp_path / "camp"
    args = ("campaign", "--out", out, "--variants", "3", "--vessels", "3-4", "--duration", "6-8", "--seed", "5")
    res = run_cli(*args, timeout=600)
    assert res.returncode in (0, 1), res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 3 and (out / "records.parquet").is_file() and (out / "records.sqlite").is_file()
    report = (out / "report.md").read_text()
    assert "## Safety table" in report and "runs without a hull-hull contact" in report
    assert len(list((out / "variants").glob("*.yaml"))) == 3
    for f in summary["failures"]:
        assert f["command"].startswith("testbed run ") and "variants/" in f["command"]
    again = run_cli(*args, timeout=600)
    assert "3 skipped" in again.stdout and "0 ran" in again.stdout, again.stdout
    # the reproducing command of a variant runs it anywhere
    v0 = sorted((out / "variants").glob("*.yaml"))[0]
    sc, _ = load(str(v0))
    assert 3 <= len(sc.vessels) <= 4 and 6.0 <= sc.timing.duration <= 8.0
    # the same spec samples the same variants; --set reaches every variant
    res = run_cli("campaign", "--out", tmp_path / "c2", "--variants", "1", "--vessels", "3-3", "--duration", "5-5",
                  "--set", "guidance.follower.spacing=time", "--max-runs", "0", timeout=600)
    assert res.returncode == 1      # nothing run yet: incomplete
    v = yaml.safe_load(next((tmp_path / "c2" / "variants").glob("*.yaml")).read_text())
    assert v["guidance"]["follower"]["spacing"] == "time"
    bad = run_cli("campaign", "--out", tmp_path / "c3", "--vessels", "5-3")
    assert bad.returncode == 2 and "vessels" in bad.stderr
