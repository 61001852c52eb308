"""Issue 14 acceptance: S3 thrust change with the default W_d against 10x W_d on every vessel.

Run: .venv/bin/python docs/allocation_wd_s3.py (two full S3 runs, about 30 s)."""
import json, sys
import numpy as np
from testbed.scenario.schema import load
from testbed.sim.runner import run_scenario
from pathlib import Path
import tempfile

def run(extra):
    names = ["leader", "follower1", "follower2"]
    ov = [f"vessels.{n}.controller.settings.allocation.wd_diag={x}" for n in names for x in extra]
    sc, text = load("S3", ov + ["outputs.mcap=false", "outputs.plots=false"])
    with tempfile.TemporaryDirectory() as d:
        k = run_scenario(sc, text, Path(d)).kpis
    return {n: k["vessels"][n]["thrust_change"] for n in names}, {n: k["vessels"][n]["control_rmse"] for n in names}

a, ca = run([])
b, cb = run(["[40.0,40.0,40.0,40.0]"])
for n in a:
    print(f"{n}: thrust change {a[n]:.3f} -> {b[n]:.3f} N ({100*(b[n]/a[n]-1):+.0f} %), control RMSE {ca[n]:.3f} -> {cb[n]:.3f} m")
ma, mb = np.mean(list(a.values())), np.mean(list(b.values()))
print(f"mean: {ma:.3f} -> {mb:.3f} N ({100*(mb/ma-1):+.0f} %)")
