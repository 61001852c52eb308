"""testbed tune: the protocol end to end at a small budget for every built-in controller,
resuming without recomputing, the settings decoding and the tuned overrides."""

from __future__ import annotations

import json
import sqlite3
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from testbed.studies import tune as T

ROOT = Path(__file__).resolve().parents[1]
SMALL = dict(budget=6, workers=1, duration=10.0, warmup=3.0, progress=False, echo=lambda *a: None)


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """pi, nmpc and flmpc tuned at budget 6 (2 candidates x 3 scenarios, 10 s runs) into one
    root; pi first interrupted after 4 runs (max_runs), then resumed to the end."""
    root = tmp_path_factory.mktemp("tune")
    tdir = root / "tuned"
    out = {}
    first = T.tune("pi", root / "out", tuned_dir=tdir, max_runs=4, **SMALL)
    db = root / "out" / "sweep" / "records.sqlite"
    con = sqlite3.connect(db)
    before = dict(con.execute("SELECT run_id, finished_at FROM records").fetchall())
    con.close()
    out["pi_interrupted"] = (first, before)
    for c in ("pi", "nmpc", "flmpc"):
        out[c] = T.tune(c, root / "out", tuned_dir=tdir, **SMALL)
    con = sqlite3.connect(db)
    out["after"] = dict(con.execute("SELECT run_id, finished_at FROM records").fetchall())
    con.close()
    out["root"] = root
    return out


@pytest.mark.parametrize("controller", ["pi", "nmpc", "flmpc"])
def test_tune_end_to_end_small_budget(tuned, controller):
    from controllers import registry

    res = tuned[controller]
    assert res.complete and len(res.candidates) == 2          # 6 runs / 3 scenarios
    c0 = res.candidates[0]
    assert c0["settings"] == {} and c0["round"] == 0          # the hand-set defaults first
    assert res.candidates[1]["round"] == 1                    # one evolution-strategy round
    assert all(np.isfinite(c["score"]) for c in res.candidates)
    data = yaml.safe_load(res.tuned_path.read_text())
    assert data["controller"] == controller and data["lag_aware"] is True
    registry.make_settings(controller, data["settings"])      # the tuned settings validate
    prov = data["provenance"]
    for k in ("budget_runs", "candidates", "seeds", "objective", "constraints", "date", "code_version",
              "wall_time_s", "method"):
        assert k in prov, k
    assert prov["budget_runs"] == 6 and prov["runs_per_candidate"] == 3
    assert (res.out_dir / "report.md").is_file() and (res.out_dir / "convergence.png").is_file()
    tj = json.loads((res.out_dir / "tune.json").read_text())
    assert tj["complete"] and len(tj["candidates"]) == 2
    assert (res.out_dir / "rounds" / "round_01.yaml").is_file()   # ordinary study files


def test_interrupted_tune_resumes_without_recomputing(tuned):
    first, before = tuned["pi_interrupted"]
    assert not first.complete and first.runs_ran == 4 and first.tuned_path is None
    assert len(before) == 4
    second = tuned["pi"]
    after = tuned["after"]
    assert all(after[k] == v for k, v in before.items())      # nothing finished was rerun
    # pi: reference 3 + candidates 2 x 3, the defaults' runs being the reference's: 6 runs
    assert second.runs_ran == 6 - 4 and second.complete
    # nmpc and flmpc found the reference finished (one database for every tune)
    assert tuned["nmpc"].runs_ran == 6 and tuned["flmpc"].runs_ran == 6
    again = T.tune("pi", tuned["root"] / "out", tuned_dir=tuned["root"] / "tuned", **SMALL)
    assert again.runs_ran == 0 and again.complete
    assert [c["score"] for c in again.candidates] == [c["score"] for c in second.candidates]


def test_candidate_settings_decoding():
    params = [T.TuneParameter(name="kp_scale", keys="kp.*", scale=(0.5, 2.0), log=True),
              T.TuneParameter(name="kxy", keys=["k_pos.0", "k_pos.1"], range=(0.1, 1.0)),
              T.TuneParameter(name="wd", keys="allocation.wd_diag.*", range=(0.1, 100.0), log=True)]
    values, changes = T.candidate_settings("pi", params, np.array([1.0, 0.0, 0.5]))
    assert values == {"kp_scale": 2.0, "kxy": 0.1, "wd": pytest.approx(3.162, rel=1e-3)}
    assert changes["kp"] == [30.0, 50.0, 6.0] and changes["k_pos"] == [0.1, 0.1, 1.0]
    assert changes["allocation"] == {"wd_diag": [3.162] * 4}
    fl = [T.TuneParameter(name="form", keys="velocity_reference", choices=["paper", "correction"])]
    assert T.candidate_settings("flmpc", fl, np.array([0.9]))[1] == {"velocity_reference": "correction"}
    assert T.candidate_settings("flmpc", fl, np.array([0.1]))[1] == {}        # the default
    # values go through --set as YAML: small floats must stay floats
    assert yaml.safe_load(T._yaml_value(1e-05)) == 1e-05
    assert yaml.safe_load(T._yaml_value([2e-05, 0.5, "x"])) == [2e-05, 0.5, "x"]
    ov = T.settings_overrides("leader", {"beta": 4.0, "allocation": {"wd_diag": [1.0] * 4}})
    assert ov == ["vessels.leader.controller.settings.beta=4.0",
                  "vessels.leader.controller.settings.allocation.wd_diag=[1.0, 1.0, 1.0, 1.0]"]


def test_bad_spec_is_refused_naming_the_field(tmp_path):
    p = tmp_path / "tune.yaml"
    p.write_text(textwrap.dedent("""\
        name: t
        scenarios: [T1_basin.yaml]
        controllers:
          pi:
            - {name: x, keys: "kp.7", range: [1, 2]}
        """))
    with pytest.raises(T.TuneError, match=r"controllers.pi.0.keys"):
        T.load_spec(p)
    with pytest.raises(T.TuneError, match="no parameters for 'lqr'"):
        T.tune("lqr", tmp_path / "o", spec_path=ROOT / "scenarios/tuning/tune.yaml", progress=False)


def test_tuned_overrides_per_vessel_and_lag_rule(tmp_path):
    from testbed.scenario.schema import load

    (tmp_path / "pi.yaml").write_text(yaml.safe_dump(
        {"controller": "pi", "settings": {"k_pos": [0.3, 0.3, 1.0]}, "lag_aware": True}))
    (tmp_path / "flmpc.yaml").write_text(yaml.safe_dump(
        {"controller": "flmpc", "settings": {"beta": 4.0, "velocity_reference": "correction"},
         "lag_aware": True}))
    ov, missing = T.tuned_overrides("E4", tuned_dir=tmp_path)     # PI leader, FL-MPC follower, field
    assert missing == []
    assert "vessels.leader.controller.settings.k_pos=[0.3, 0.3, 1.0]" in ov
    assert "vessels.follower1.controller.settings.beta=4.0" in ov
    assert "vessels.leader.controller.settings.allocation.lag_time_constant=0.15" in ov
    assert "vessels.follower1.controller.settings.allocation.lag_time_constant=0.15" in ov
    sc, _ = load("E4", ov)
    assert sc.vessels[1].controller.settings["velocity_reference"] == "correction"
    ov, missing = T.tuned_overrides("S2", tuned_dir=tmp_path)     # NMPC, no tuned file, nominal
    assert ov == [] and missing == ["nmpc"]
    ov, _ = T.tuned_overrides("S3", tuned_dir=tmp_path)           # nominal plant: no lag model
    assert not any("lag_time_constant" in o for o in ov)


def test_cases_design_plans_one_run_per_case_scenario_seed(tmp_path):
    from testbed.studies.study import StudyError, plan

    p = tmp_path / "s.yaml"
    p.write_text(textwrap.dedent("""\
        name: cases
        scenarios: [S4]
        controllers:
          - {name: a}
          - {name: b, overrides: ["vessels.all.controller.settings.k_pos=[1.0, 1.0, 1.0]"]}
        design: {kind: cases}
        seeds: [0, 1]
        """))
    pl = plan(p)
    assert [r.label for r in pl.runs] == ["S4/a/nominal/s0", "S4/a/nominal/s1", "S4/b/nominal/s0",
                                          "S4/b/nominal/s1"]
    p.write_text(p.read_text() + "parameters:\n  - {name: m, target: vessels.all.plant_params.m11, scale: [0.9]}\n")
    with pytest.raises(StudyError, match="perturbs nothing"):
        plan(p)
