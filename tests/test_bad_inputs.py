"""The bad-input corpus (tests/bad_inputs/manifest.yaml): every command refuses bad files and
flags with one line on stderr, exit code 2 and nothing written; odd-but-valid files (CRLF,
BOM, no final newline, spaces around numbers) work."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from conftest import ROOT

CORPUS = ROOT / "tests" / "bad_inputs"
FILES = CORPUS / "files"
MANIFEST = yaml.safe_load((CORPUS / "manifest.yaml").read_text())
CASES = MANIFEST["cases"]


def _snapshot(*dirs: Path) -> dict:
    out = {}
    for d in dirs:
        for p in sorted(d.rglob("*")):
            st = p.lstat()
            out[str(p)] = (p.is_dir(), st.st_size, st.st_mtime_ns)
    return out


@pytest.fixture(scope="session")
def gen(tmp_path_factory) -> Path:
    """Inputs that need a real run: a finished 2 s S4 run log, a truncated copy, a scenario
    YAML named .mcap, and a 60 s identification log made odd (BOM, CRLF, spaces, no final
    newline)."""
    from testbed.identify.excitation import excitation
    from testbed.scenario.schema import load
    from testbed.sim.replay import replay
    from testbed.sim.runner import run_scenario

    d = tmp_path_factory.mktemp("gen")
    sc, text = load("S4", ["timing.duration=2", "outputs.plots=false"])
    run_scenario(sc, text, d / "run")
    shutil.copy(d / "run" / "run.mcap", d / "run.mcap")
    (d / "truncated.mcap").write_bytes((d / "run.mcap").read_bytes()[:3000])
    shutil.copy(ROOT / "scenarios" / "S1.yaml", d / "scenario_named.mcap")
    t, u = excitation("multisine", 60.0, 4, 0.1, f_min=0.02)
    rows, u_out = replay(t, u, 60.0, 0.1, return_thrust=True)
    lines = ["t , x , y , psi , u1 , u2 , u3 , u4"]
    for k in range(len(t)):
        r = rows[k]
        lines.append(" , ".join([f"{r[0]:.1f}", *(repr(float(v)) for v in r[1:4]),
                                 *(f" {float(v)!r} " for v in u_out[k])]))
    (d / "id_odd.csv").write_bytes(b"\xef\xbb\xbf" + "\r\n".join(lines).encode())
    shutil.rmtree(d / "run")
    return d


def _fill(x: str, tmp: Path, gen_dir: Path) -> str:
    return (x.replace("{files}", str(FILES)).replace("{gen}", str(gen_dir)).replace("{out}", str(tmp / "out"))
            .replace("{tmp}", str(tmp)))


def test_corpus_size_and_coverage():
    from testbed.cli import app, bench_app

    ids = [c["id"] for c in CASES]
    assert len(ids) == len(set(ids)), [i for i, n in Counter(ids).items() if n > 1]
    assert len(CASES) >= 60
    per = Counter(" ".join(c["argv"][:2]) if c["argv"][0] == "bench" else c["argv"][0] for c in CASES)
    commands = [c.name or c.callback.__name__.replace("_", "-") for c in app.registered_commands]
    commands += [f"bench {c.name}" for c in bench_app.registered_commands]
    for cmd in commands:
        assert per[cmd] >= 4, f"{cmd}: {per[cmd]} case(s); every command needs at least 4"
    # every file kind: scenario, study, thrust CSV, identification log, MCAP, params.json, flags
    text = yaml.safe_dump(CASES)
    for kind in ("random.bin", "empty.txt", "garbage.mcap", "truncated.mcap", "foreign.mcap", "params_",
                 "thrust_", "id_", "study_", "Invalid value", "No such option"):
        assert kind in text, kind
    assert sum(c.get("exit", 2) == 0 for c in CASES) >= 5          # odd-but-valid files


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_bad_input(case, tmp_path, gen, monkeypatch):
    from testbed.cli import app

    monkeypatch.chdir(tmp_path)
    argv = [_fill(a, tmp_path, gen) for a in case["argv"]]
    before = _snapshot(tmp_path, FILES, gen)
    res = CliRunner().invoke(app, argv)
    want = case.get("exit", 2)
    err = res.stderr.strip()
    assert res.exception is None or isinstance(res.exception, SystemExit), (
        f"{case['id']}: raised {type(res.exception).__name__}: {res.exception}\n{err}")
    assert "Traceback" not in err + res.stdout, err
    assert res.exit_code == want, f"{case['id']}: exit {res.exit_code}, expected {want}\nstderr: {err}\n{res.stdout}"
    msg = _fill(case["message"], tmp_path, gen)
    if want == 0:
        assert msg in res.stdout, res.stdout
        for w in case["writes"]:
            assert Path(_fill(w, tmp_path, gen)).is_file(), w
        after = _snapshot(FILES, gen)
        assert after == {k: v for k, v in before.items() if k in after}, "an input file changed"
        return
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"{case['id']}: {len(lines)} lines on stderr:\n{err}"
    assert lines[0].startswith("error: "), lines[0]
    assert msg in lines[0], f"{case['id']}: {msg!r} not in {lines[0]!r}"
    assert not (tmp_path / "out").exists()
    assert _snapshot(tmp_path, FILES, gen) == before, f"{case['id']}: wrote something"


@pytest.mark.parametrize("case_id", ["run-binary-file", "rerun-truncated", "replay-nan", "identify-foreign-mcap",
                                     "sweep-zero-workers", "render-bad-size", "run-seed-not-int"])
def test_bad_input_through_the_entry_point(case_id, tmp_path, gen):
    """The same one line and exit code from the real `python -m testbed` process."""
    case = next(c for c in CASES if c["id"] == case_id)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    before = _snapshot(tmp_path, FILES)
    p = subprocess.run([sys.executable, "-m", "testbed", *[_fill(a, tmp_path, gen) for a in case["argv"]]],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2, p.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and _fill(case["message"], tmp_path, gen) in lines[0], \
        p.stderr
    assert _snapshot(tmp_path, FILES) == before


def test_shipped_files_are_what_make_files_writes(tmp_path):
    """The corpus's files are reproducible from make_files.py (and nothing else is in there)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_files", CORPUS / "make_files.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.HERE = tmp_path
    mod.main()
    made = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    shipped = {p.name: p.read_bytes() for p in FILES.iterdir()}
    assert made == shipped
