"""Imports point one way.

* controllers/ never imports MuJoCo, dm_control or the testbed;
* testbed/ never imports a particular controller: only the protocol, the registry, the
  design model, the ideal channel (and the controllers' benchmark and conformance battery);
* inside testbed/, each subpackage imports only the ones below it in LAYERS (its job's
  dependencies); nothing imports the CLI.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN_IN_CONTROLLERS = ("mujoco", "dm_control", "testbed")
ALLOWED_CONTROLLER_MODULES_IN_TESTBED = ("controllers.protocol", "controllers.registry",
                                         "controllers.fossen", "controllers.comm", "controllers.bench",
                                         "controllers.conformance")

# subpackage (or top-level module) of testbed -> what it may import from testbed
_BASE = {"resources", "machine", "errors", "workers", "__version__"}
LAYERS = {
    "plant": _BASE,
    "world": _BASE | {"plant"},
    "scenario": _BASE | {"plant", "world"},
    "sim": _BASE | {"plant", "world", "scenario", "logs", "viz"},
    "logs": _BASE | {"plant", "sim.observers"},
    "viz": _BASE | {"plant", "scenario", "sim", "logs"},
    "envs": _BASE | {"plant", "world", "scenario", "sim"},
    "identify": _BASE | {"plant", "world", "scenario", "sim", "logs", "viz"},
    "studies": _BASE | {"plant", "world", "scenario", "sim", "logs", "viz"},
    "regression": _BASE | {"plant", "world", "scenario", "sim", "logs", "viz"},
    "reports": _BASE | {"plant", "world", "scenario", "sim", "logs", "viz", "studies"},
    "bench": _BASE | {"plant", "world", "scenario", "sim", "logs", "viz"},
    "check": _BASE | {"plant", "world", "scenario", "sim"},
    "api": _BASE | {"plant", "world", "scenario", "sim", "logs", "viz", "envs"},
    "resources": set(), "machine": set(), "progress": set(), "errors": set(), "workers": set(),
    "__init__": {"api", "sim", "envs"},
    "cli": None,          # the CLI may import anything
    "__main__": {"cli"},
}


def _imports(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
            for a in node.names:
                yield f"{node.module}.{a.name}"


def test_controllers_do_not_import_the_plant():
    files = sorted((ROOT / "controllers").rglob("*.py"))
    assert files
    for f in files:
        for mod in _imports(f):
            assert mod.split(".")[0] not in FORBIDDEN_IN_CONTROLLERS, f"{f}: imports {mod}"


def test_testbed_does_not_import_a_particular_controller():
    for f in sorted((ROOT / "testbed").rglob("*.py")):
        for mod in _imports(f):
            if mod.startswith("controllers.") and mod.count(".") >= 1:
                ok = any(mod == a or mod.startswith(a + ".") for a in ALLOWED_CONTROLLER_MODULES_IN_TESTBED)
                assert ok, f"{f}: imports {mod}"


def _unit(f: Path) -> str:
    rel = f.relative_to(ROOT / "testbed").parts
    return rel[0][:-3] if len(rel) == 1 else rel[0]


def test_testbed_subpackages_import_in_one_direction():
    files = sorted((ROOT / "testbed").rglob("*.py"))
    units = {_unit(f) for f in files}
    assert {"plant", "world", "scenario", "sim", "logs", "viz"} <= units
    assert units <= set(LAYERS), f"a new subpackage needs its row in LAYERS: {sorted(units - set(LAYERS))}"
    for f in files:
        me = _unit(f)
        allowed = LAYERS[me]
        for mod in _imports(f):
            parts = mod.split(".")
            if parts[0] != "testbed" or len(parts) < 2 or parts[1] == me:
                continue
            if parts[1] == "cli":
                assert me == "__main__", f"{f}: imports the CLI ({mod})"
            if allowed is None:
                continue
            target = parts[1]
            ok = target in allowed or ".".join(parts[1:3]) in allowed
            assert ok, f"{f}: {me}/ may not import testbed.{target} ({mod}); allowed {sorted(allowed)}"


def test_the_run_key_hashes_exactly_the_run_packages():
    """The sweep's run id changes with the code that determines a run, and only with it."""
    from testbed.studies.study import RUN_PACKAGES

    assert set(RUN_PACKAGES) == {"plant", "world", "scenario", "sim"}
    # what those packages import from testbed stays among them (plus the run's outputs: logs,
    # viz, which never change a result) - else the hash would miss code that changes runs
    for pkg in RUN_PACKAGES:
        extra = LAYERS[pkg] - set(RUN_PACKAGES) - _BASE
        assert extra <= {"logs", "viz"}, (pkg, extra)


def test_no_global_numpy_random():
    import re

    pat = re.compile(r"np\.random\.(seed|rand|randn|randint|normal|uniform|choice|random)\(")
    for d in ("testbed", "controllers", "scenarios"):
        for f in (ROOT / d).rglob("*.py"):
            assert not pat.search(f.read_text()), f
