import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("MUJOCO_GL", "egl")
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


PLATFORM_ONLY = "platform-only:"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A skip is a failure unless its reason starts with "platform-only:" (a test that cannot
    run on this kind of machine at all), and an xfail (or xpass) is always one: it would hide
    a failure. tests/test_suite_policy.py checks the source too."""
    outcome = yield
    rep = outcome.get_result()
    if hasattr(rep, "wasxfail"):
        rep.outcome = "failed"
        rep.longrepr = f"{item.nodeid}: xfail is not allowed (tests/conftest.py): {rep.wasxfail}"
        del rep.wasxfail
        return
    if rep.skipped:
        reason = rep.longrepr[2] if isinstance(rep.longrepr, tuple) else str(rep.longrepr)
        if not reason.removeprefix("Skipped: ").startswith(PLATFORM_ONLY):
            rep.outcome = "failed"
            rep.longrepr = (f"{item.nodeid} skipped without a '{PLATFORM_ONLY} ...' reason "
                            f"(tests/conftest.py): {reason}")


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def vessel_params():
    from testbed.plant.vessel_model import VesselParams

    return VesselParams.load()


@pytest.fixture(scope="session")
def design_params(vessel_params):
    from controllers.fossen import FossenParams

    return FossenParams.from_yaml(ROOT / "models" / "roboat" / "params.yaml")


def run_cli(*args, cwd=None, timeout=300):
    import subprocess

    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "testbed", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd or ROOT, env=env, timeout=timeout)


@pytest.fixture(scope="session")
def short_runs(tmp_path_factory):
    """S1 (nominal plant) and E2 (field plant: sensors, so the EKF estimate is logged; thruster
    lag, so commanded and produced thrust differ), 20 s each, with their run.mcap and the
    Foxglove layout.json beside it: {name: run folder}."""
    import testbed

    base = tmp_path_factory.mktemp("short_runs")
    out = {}
    for name in ("S1", "E2"):
        res = testbed.run(name, overrides=["timing.duration=20", "timing.kpi_warmup=5", "outputs.plots=false"],
                          out=base / name)
        assert res.status == "ok"
        out[name] = base / name
    return out
