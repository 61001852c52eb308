"""The Foxglove layout of a run (testbed/logs/layout.py), written beside every run.mcap and by
`testbed layout`: its structure is the app's layout file, and every topic it names is in the
run's MCAP (S1 and E2: conftest.short_runs)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from testbed.logs.layout import layout_topics
from testbed.logs.log_reader import read_run

ROOT = Path(__file__).resolve().parents[1]
APP_PANEL_TYPES = {"3D", "Plot", "RosOut", "RawMessages", "Tab", "Table"}


def _cli(*args):
    """The CLI in this process (typer's test runner)."""
    from typer.testing import CliRunner

    from testbed.cli import app

    return CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "200"})


def _tree_ids(node, acc):
    if isinstance(node, str):
        acc.append(node)
    else:
        assert set(node) == {"direction", "first", "second", "splitPercentage"}, node
        assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
        _tree_ids(node["first"], acc)
        _tree_ids(node["second"], acc)
    return acc


def _check_app_layout(layout: dict) -> list[str]:
    """Structure of the app's layout file; returns every panel id reachable from the root."""
    assert {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"} <= set(layout)
    seen, todo = [], _tree_ids(layout["layout"], [])
    while todo:
        pid = todo.pop(0)
        seen.append(pid)
        assert pid in layout["configById"], pid
        kind = pid.split("!", 1)[0]
        assert kind in APP_PANEL_TYPES, pid
        if kind == "Tab":
            for tab in layout["configById"][pid]["tabs"]:
                todo += _tree_ids(tab["layout"], [])
    assert sorted(seen) == sorted(layout["configById"]), "panels in configById but not in the layout tree"
    return seen


@pytest.mark.parametrize("name", ["S1", "E2"])
def test_every_topic_of_the_layout_is_in_the_runs_mcap(short_runs, name):
    rec = read_run(short_runs[name] / "run.mcap")
    layout = json.loads((short_runs[name] / "layout.json").read_text())   # written beside every run's MCAP
    ids = _check_app_layout(layout)
    topics = layout_topics(layout)
    missing = topics - set(rec.topics)
    assert not missing, missing
    # what it shows: the map, hulls and plans in frame world; per vessel error, heading,
    # speeds and the four thrusts; solver times; the events; the KPIs
    three_d = [layout["configById"][i] for i in ids if i.startswith("3D!")]
    assert len(three_d) == 1 and three_d[0]["followTf"] == "world"
    assert {"/scene/map", *(f"/{v}/plan" for v in rec.vessels)} <= set(three_d[0]["topics"])
    plots = [p["value"] for i in ids if i.startswith("Plot!") for p in layout["configById"][i]["paths"]]
    for v in rec.vessels:
        assert {f"/{v}/error.position_error", f"/{v}/state.psi", f"/{v}/state.u", f"/{v}/state.v",
                f"/{v}/state.r", *(f"/{v}/thrust.u{k}" for k in range(1, 5))} <= set(plots)
        comps = [t.rsplit("/", 1)[1] for t in rec.topics if t.startswith(f"/{v}/solver/")]
        assert comps and {f"/{v}/solver/{c}.solve_time_ms" for c in comps} <= set(plots)
        if name == "E2":
            assert f"/{v}/estimate.psi" in plots
    assert {"/events", "/kpis"} <= topics


def test_layout_command_from_a_scenario_and_from_a_log(short_runs, tmp_path):
    res = _cli("layout", "E2", "--out", str(tmp_path / "e2.json"))
    assert res.exit_code == 0, res.output
    from_scenario = json.loads((tmp_path / "e2.json").read_text())
    assert from_scenario == json.loads((short_runs["E2"] / "layout.json").read_text())
    res = _cli("layout", str(short_runs["S1"] / "run.mcap"), "--out", str(tmp_path / "s1.json"))
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "s1.json").read_text()) == json.loads((short_runs["S1"] / "layout.json").read_text())




def test_the_error_topic_holds_the_kpi_terms(short_runs):
    """/<vessel>/error's position and heading errors are the terms the control and heading
    RMSE average (testbed/sim/kpis.py): their RMS over the KPI window is the KPI."""
    for name, d in short_runs.items():
        rec = read_run(d / "run.mcap")
        kpis = json.loads((d / "kpis.json").read_text())
        for v in rec.vessels:
            err = rec.json_messages[f"/{v}/error"]
            t = np.array([m["t"] for m in err])
            sel = [k for k in range(1, len(err)) if t[k - 1] >= 5.0 - 1e-9]       # kpi_warmup = 5
            pos = np.array([err[k]["position_error"] for k in sel])
            head = np.array([err[k]["heading_error"] for k in sel])
            assert err[0]["position_error"] is None
            np.testing.assert_allclose(np.sqrt(np.mean(pos ** 2)), kpis["vessels"][v]["control_rmse"], rtol=1e-12)
            np.testing.assert_allclose(np.sqrt(np.mean(head ** 2)), kpis["vessels"][v]["heading_rmse"],
                                       rtol=1e-12, atol=1e-15)
