"""Scenario files: registry conformance and strict validation of bad input."""

import json
import re
import shutil

import pytest
import yaml

from conftest import run_cli
from testbed.scenario.schema import ScenarioError, load, registry

TABLE_II = {  # test: (vessels, leader ctrl, follower ctrl, leader local planner)
    "S1": (3, "pi", "pi", True), "S2": (3, "nmpc", "nmpc", True), "S3": (3, "flmpc", "flmpc", True),
    "S4": (3, "pi", "pi", False), "S5": (3, "nmpc", "nmpc", False), "S6": (3, "flmpc", "flmpc", False),
    "E2": (2, "nmpc", "nmpc", True), "E3": (2, "flmpc", "flmpc", True), "E4": (2, "pi", "flmpc", False),
    "E5": (2, "nmpc", "nmpc", False), "E6": (2, "flmpc", "flmpc", False),
}


def test_registry_holds_table_two():
    reg = registry()
    for name, (n, lc, fc, lp) in TABLE_II.items():
        sc, _ = load(name)
        assert len(sc.vessels) == n
        assert sc.leader.controller.name == lc and sc.leader.local_planner == lp
        for v in sc.vessels:
            if v.role == "follower":
                assert v.controller.name == fc and v.local_planner
                assert v.formation.headway == 5.0 and abs(v.formation.offset) == 2.0
        assert sc.timing.control_period == 0.5 and sc.timing.kpi_warmup == 60.0
        assert name in reg
    s1, _ = load("S1")
    assert len(s1.map.obstacles) == 1  # one static object on the route


def _write(tmp_path, data, name="bad.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def _base():
    from testbed.scenario.schema import _load_raw, resolve

    return _load_raw(resolve("S3"))


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d.update(colour="red"), "colour"),
    (lambda d: d["timing"].update(duration="long"), "timing.duration"),
    (lambda d: d["vessels"][0].update(plant_params={"m11": -3.0}), "vessels.0.plant_params"),
    (lambda d: d["route"]["waypoints"].__setitem__(1, [0.0, 60.0]), "route.waypoints.1"),
    (lambda d: d["vessels"][1]["controller"].update(name="nmcp"), "vessels.1.controller.name"),
    (lambda d: d["timing"].update(duration=0), "timing.duration"),
    (lambda d: d["timing"].update(control_period=0.5013), "timing"),
    (lambda d: d["vessels"][0]["controller"].update(settings={"horizon": 0}), "vessels.0.controller.settings"),
])
def test_bad_scenario_is_refused(tmp_path, mutate, field):
    data = _base()
    mutate(data)
    path = _write(tmp_path, data)
    with pytest.raises(ScenarioError, match=re.escape(field)) as exc:
        load(str(path))
    msg = str(exc.value)
    assert str(path) in msg and field in msg, msg
    out = tmp_path / "out"
    res = run_cli("run", path, "--out", out)
    assert res.returncode == 2, res.stderr
    assert field in res.stderr and str(path) in res.stderr
    assert not out.exists()


def test_set_overrides_are_validated(tmp_path):
    sc, _ = load("S2", ["vessels.leader.controller.settings.horizon=8", "seed=7"])
    assert sc.leader.controller.settings["horizon"] == 8 and sc.seed == 7
    with pytest.raises(ScenarioError, match="timing.physics_dt"):
        load("S2", ["timing.physics_dt=-1"])


def test_schema_export(tmp_path):
    out = tmp_path / "schema.json"
    res = run_cli("schema", "--out", out)
    assert res.returncode == 0, res.stderr
    schema = json.loads(out.read_text())
    assert schema["additionalProperties"] is False
    assert "timing" in schema["properties"] and "vessels" in schema["properties"]
