"""The package works from an installed wheel, not only from a checkout: models/ and
scenarios/ travel as package data, and the console commands find them."""

import os
import subprocess
import sys
from pathlib import Path

from conftest import ROOT


def test_wheel_carries_models_and_scenarios_and_runs(tmp_path):
    dist = tmp_path / "dist"
    res = subprocess.run([sys.executable, "-m", "hatchling", "build", "-t", "wheel", "-d", str(dist)],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    wheel = next(dist.glob("roboat_testbed-*.whl"))
    target = tmp_path / "site"
    res = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--quiet",
                          "--target", str(target), str(wheel)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert (target / "testbed/_data/models/roboat/params.yaml").is_file()
    assert (target / "testbed/_data/scenarios/S1.yaml").is_file()
    env = dict(os.environ, PYTHONPATH=str(target))
    work = tmp_path / "elsewhere"
    work.mkdir()
    probe = ("import testbed, controllers, sys; from testbed import resources; "
             "print(testbed.__file__); print(resources.models_dir()); print(resources.scenarios_dir())")
    res = subprocess.run([sys.executable, "-c", probe], cwd=work, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    assert all(line.startswith(str(target)) for line in lines), lines
    res = subprocess.run([sys.executable, "-m", "testbed", "list"], cwd=work, env=env, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0 and "S3" in res.stdout and "fault_solver" in res.stdout, res.stderr
    (work / "thrust.csv").write_text("t,u1,u2,u3,u4\n0,2,2,0,0\n")
    res = subprocess.run([sys.executable, "-m", "testbed", "replay", "--thrust", "thrust.csv", "--duration", "2",
                          "--out", "out.csv"], cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert (work / "out.csv").read_text().startswith("t,x,y,psi,u,v,r")
