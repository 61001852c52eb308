"""`testbed replay` input checking: one-line error naming row and column, exit 2, no output."""

import numpy as np
import pytest

from conftest import run_cli

GOOD = "t,u1,u2,u3,u4\n0,1,1,0,0\n1.5,2,2,0,0\n"


@pytest.mark.parametrize("text, needle", [
    ("t,u1,u2,u3\n0,1,1,0\n", "missing column(s) u4"),
    ("t,u1,u2,u3,u4\n0,1,1,0,0\n2,1,1,0,0\n1,1,1,0,0\n", "row 4, column t"),
    ("t,u1,u2,u3,u4\n0,1,nan,0,0\n", "row 2, column u2"),
    ("t,u1,u2,u3,u4\n0,1,1,0,0\n1,1,1,abc,0\n", "row 3, column u3"),
    ("t,u1,u2,u3,u4\n0,1,1,0,0\n1,1,1,0,0\n1,1,1,0,0\n", "row 4, column t"),
    ("", "empty file"),
])
def test_bad_thrust_csv(tmp_path, text, needle):
    thr = tmp_path / "bad.csv"
    thr.write_text(text)
    out = tmp_path / "out.csv"
    res = run_cli("replay", "--thrust", thr, "--duration", 5, "--out", out)
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    assert needle in lines[0] and str(thr) in lines[0]
    assert not out.exists()
    assert not list(tmp_path.glob(".out.csv*"))


def test_bad_options(tmp_path):
    thr = tmp_path / "ok.csv"
    thr.write_text(GOOD)
    out = tmp_path / "out.csv"
    for args, needle in ((["--duration", "-1"], "--duration"), (["--duration", "3", "--plant", "fancy"], "--plant"),
                         (["--duration", "3", "--initial", "1,2"], "--initial"),
                         (["--duration", "3", "--dt", "0"], "--dt")):
        res = run_cli("replay", "--thrust", thr, "--out", out, *args)
        assert res.returncode == 2 and needle in res.stderr, res.stderr
        assert not out.exists()


def test_output_rows_and_hold_semantics(tmp_path):
    thr = tmp_path / "ok.csv"
    thr.write_text(GOOD)
    out = tmp_path / "out.csv"
    res = run_cli("replay", "--thrust", thr, "--duration", 3.05, "--dt", 0.5, "--out", out)
    assert res.returncode == 0, res.stderr
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 0], np.arange(7) * 0.5)
    # before t = 1.5 s the surge force is 2 N, after 4 N: acceleration at rest 2/m11
    assert data[1, 4] == pytest.approx(2.0 / 6.012 * (1 - np.exp(-0.5 * 6.012 / 12.982)), rel=1e-6)


def test_field_plant_replay_is_seeded_and_differs_from_nominal(tmp_path):
    thr = tmp_path / "ok.csv"
    thr.write_text("t,u1,u2,u3,u4\n0,4,4,0,0\n")
    outs = {}
    for name, args in (("nom", ["--plant", "nominal"]), ("f1", ["--plant", "field", "--seed", "3"]),
                       ("f2", ["--plant", "field", "--seed", "3"]), ("f3", ["--plant", "field", "--seed", "4"])):
        out = tmp_path / f"{name}.csv"
        res = run_cli("replay", "--thrust", thr, "--duration", 20, "--out", out, *args)
        assert res.returncode == 0, res.stderr
        outs[name] = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(outs["f1"], outs["f2"])            # same seed, same result
    assert np.abs(outs["f1"][:, 1:3] - outs["nom"][:, 1:3]).max() > 0.05   # wind, current, lag act
    assert np.abs(outs["f1"][:, 1:3] - outs["f3"][:, 1:3]).max() > 1e-6    # gusts depend on the seed
