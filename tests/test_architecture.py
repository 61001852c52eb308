"""Imports point one way: controllers/ never imports MuJoCo, dm_control or the testbed;
testbed/ never imports a particular controller (only the protocol, registry and the
design model)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN_IN_CONTROLLERS = ("mujoco", "dm_control", "testbed")
ALLOWED_CONTROLLER_MODULES_IN_TESTBED = ("controllers.protocol", "controllers.registry",
                                         "controllers.fossen", "controllers.comm", "controllers.bench", "controllers.navigation",
                                         "controllers.guidance.leader", "controllers.guidance.local_planner")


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
                base = mod
                ok = any(base == a or base.startswith(a + ".") for a in ALLOWED_CONTROLLER_MODULES_IN_TESTBED)
                assert ok, f"{f}: imports {mod}"


def test_no_global_numpy_random():
    import re

    pat = re.compile(r"np\.random\.(seed|rand|randn|randint|normal|uniform|choice|random)\(")
    for d in ("testbed", "controllers", "scenarios"):
        for f in (ROOT / d).rglob("*.py"):
            assert not pat.search(f.read_text()), f
