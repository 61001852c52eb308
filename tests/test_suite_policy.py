"""Rules the suite keeps about itself, checked on the test files' source (the runtime half,
a skip without a platform-only reason turning into a failure, is in tests/conftest.py):

* no test skips without a stated, platform-only reason (``reason="platform-only: ..."``);
  ``pytest.importorskip`` is not used at all (the test environment installs every
  dependency from requirements.lock, so a missing one is a broken install, not a skip);
  no ``xfail``;
* every ``pytest.raises`` names the message it expects (``match=``).
"""

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent
PLATFORM_ONLY = "platform-only:"


def _calls(tree):
    funcs = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            yield node
        elif id(node) not in funcs and isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute) \
                and isinstance(node.value.value, ast.Name) and node.value.value.id == "pytest" \
                and node.value.attr == "mark" and node.attr in ("skip", "skipif", "xfail"):
            yield node                       # a bare @pytest.mark.skip / xfail


def _name(node) -> str:
    f = node.func if isinstance(node, ast.Call) else node
    parts = []
    while isinstance(f, ast.Attribute):
        parts.append(f.attr)
        f = f.value
    if isinstance(f, ast.Name):
        parts.append(f.id)
    return ".".join(reversed(parts))


def _reason(call: ast.Call) -> str | None:
    for kw in call.keywords:
        if kw.arg in ("reason", "msg") and isinstance(kw.value, ast.Constant):
            return kw.value.value
    if _name(call) == "pytest.skip" and call.args and isinstance(call.args[0], ast.Constant):
        return call.args[0].value
    if _name(call) == "pytest.mark.skipif" and len(call.args) > 1 and isinstance(call.args[1], ast.Constant):
        return call.args[1].value
    return None


def _files():
    files = sorted(TESTS.rglob("*.py"))
    assert len(files) > 20
    return files


def test_no_skip_without_a_platform_only_reason():
    bad = []
    for f in _files():
        for node in _calls(ast.parse(f.read_text())):
            name = _name(node)
            where = f"{f.relative_to(TESTS)}:{node.lineno}"
            if name in ("pytest.importorskip", "importorskip"):
                bad.append(f"{where}: importorskip (dependencies are installed; a missing one must fail)")
            elif name.endswith("mark.xfail") or name == "pytest.xfail":
                bad.append(f"{where}: xfail")
            elif name in ("pytest.skip", "pytest.mark.skip", "pytest.mark.skipif", "unittest.skip",
                          "unittest.skipIf", "unittest.skipUnless"):
                r = _reason(node) if isinstance(node, ast.Call) else None
                if not (isinstance(r, str) and r.startswith(PLATFORM_ONLY)):
                    bad.append(f"{where}: {name} without reason '{PLATFORM_ONLY} ...' (got {r!r})")
    assert not bad, "\n".join(bad)


def test_every_pytest_raises_has_a_match():
    bad = []
    for f in _files():
        for node in _calls(ast.parse(f.read_text())):
            if isinstance(node, ast.Call) and _name(node) == "pytest.raises":
                if not any(kw.arg == "match" for kw in node.keywords):
                    bad.append(f"{f.relative_to(TESTS)}:{node.lineno}")
    assert not bad, "pytest.raises without match=: " + ", ".join(bad)


def test_the_checks_see_what_they_forbid(tmp_path):
    """The two checks catch the forms they forbid (so they cannot pass by not looking)."""
    src = ("import pytest\n"
           "pytest.importorskip('x')\n"
           "@pytest.mark.skip\ndef test_a(): pass\n"
           "@pytest.mark.skipif(True, reason='slow')\ndef test_b(): pass\n"
           "def test_c():\n    pytest.skip('later')\n    with pytest.raises(ValueError):\n        pass\n")
    names = [_name(n) for n in _calls(ast.parse(src))]
    assert "pytest.importorskip" in names and "pytest.mark.skip" in names and "pytest.mark.skipif" in names
    assert "pytest.skip" in names and "pytest.raises" in names
    calls = [n for n in _calls(ast.parse(src)) if isinstance(n, ast.Call)]
    assert [_reason(c) for c in calls if _name(c) in ("pytest.skip", "pytest.mark.skipif")] == ["slow", "later"]


def test_a_skip_at_run_time_fails_unless_platform_only(tmp_path):
    """The conftest hook: a skip that the source check cannot see (a helper that calls
    pytest.skip, a plugin) still fails the run unless its reason is platform-only; an xfail
    at run time always fails."""
    import shutil
    import subprocess
    import sys

    shutil.copy(TESTS / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_x.py").write_text("import pytest\n\n\ndef _helper():\n    pytest.skip('not today')\n\n\n"
                                        "def test_hidden_skip():\n    _helper()\n\n\n"
                                        "def test_platform_skip():\n    pytest.skip('platform-only: needs Windows')\n"
                                        "\n\ndef test_hidden_xfail():\n    pytest.xfail('known bug')\n")
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rA", str(tmp_path)],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert p.returncode == 1, p.stdout
    assert "FAILED" in p.stdout and "test_hidden_skip" in p.stdout and "skipped without" in p.stdout
    assert "test_hidden_xfail" in p.stdout and "xfail is not allowed" in p.stdout
    assert "2 failed, 1 skipped" in p.stdout
