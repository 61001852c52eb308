"""`testbed export` (testbed/logs/export.py): CSV, Parquet and MAT hold the values the log
reader reads, to 1e-12 (S1 and E2: conftest.short_runs); scipy.io.loadmat reads the .mat
and every name in it is a valid MATLAB identifier."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from testbed.logs.export import flatten, matlab_name
from testbed.logs.log_reader import read_run

ROOT = Path(__file__).resolve().parents[1]
MATLAB_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")


def _cli(*args):
    """The CLI in this process (typer's test runner)."""
    from typer.testing import CliRunner

    from testbed.cli import app

    return CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "200"})


def _expected(rec) -> dict[str, dict[str, np.ndarray]]:
    """The export's values computed here straight from read_run (independently of
    testbed/logs/export.py)."""
    jm = rec.json_messages
    nan = float("nan")

    def num(v):
        return nan if v is None else float(v)

    exp = {}
    for v, st in rec.states.items():
        cols = {k: st[k] for k in ("t", "x", "y", "psi", "u", "v", "r")}
        for i in range(4):
            cols[f"thrust_cmd_{i + 1}"] = rec.thrust[v]["u"][:, i]
            cols[f"thrust_applied_{i + 1}"] = np.array([num(m[f"u{i + 1}"]) for m in jm[f"/{v}/thrust_applied"]])
        exp[f"{v}_state"] = cols
        refs = jm[f"/{v}/reference"]
        ctl = {"t": np.array([m["t"] for m in refs]),
               "ref_x": np.array([num(m["reference"]["x"][1]) for m in refs]),
               "ref_psi": np.array([num(m["reference"]["psi"][1]) for m in refs]),
               "global_ref_y": np.array([num(m["global_reference"]["y"][1]) for m in refs])}
        for f in ("position_error", "heading_error", "guidance_error"):
            ctl[f] = np.array([num(m[f]) for m in jm[f"/{v}/error"]])
        for t in rec.topics:
            if t.startswith(f"/{v}/solver/"):
                c = t.rsplit("/", 1)[1]
                ctl[f"{c}_solve_time_ms"] = np.array([num(m["solve_time_ms"]) for m in jm[t]])
                ctl[f"{c}_status"] = np.array([str(m["status"]) for m in jm[t]], dtype=object)
                ctl[f"{c}_failed"] = np.array([bool(m["failed"]) for m in jm[t]])
        exp[f"{v}_control"] = ctl
        if f"/{v}/estimate" in jm:
            exp[f"{v}_estimate"] = {k: np.array([num(m[k]) for m in jm[f"/{v}/estimate"]])
                                    for k in ("t", "x", "y", "psi", "u", "v", "r", "position_sigma", "own_margin")}
    exp["events"] = {"t": np.array([e.t for e in rec.events]),
                     "name": np.array([e.name for e in rec.events], dtype=object),
                     "message": np.array([e.message for e in rec.events], dtype=object)}
    return exp


def _assert_equal(got, want, what):
    if want.dtype == object:
        assert [str(x) for x in got] == [str(x) for x in want], what
    elif want.dtype == bool:
        assert [bool(x) for x in got] == [bool(x) for x in want], what
    else:
        np.testing.assert_allclose(np.asarray(got, dtype=float), want, rtol=0, atol=1e-12, equal_nan=True,
                                   err_msg=what)


def _read_csv(path: Path) -> dict[str, list[str]]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return {c: [r[i] for r in rows[1:]] for i, c in enumerate(rows[0])}


def _csv_value(s: str, want_dtype):
    if want_dtype == object:
        return s
    if want_dtype == bool:
        return {"true": True, "false": False}[s]
    return float(s)        # "NaN" reads as nan


@pytest.mark.parametrize("name", ["S1", "E2"])
def test_export_round_trips_csv_parquet_mat(short_runs, name, tmp_path):
    import pyarrow.parquet as pq
    import scipy.io

    mcap = short_runs[name] / "run.mcap"
    rec = read_run(mcap)
    exp = _expected(rec)
    assert (name == "E2") == any(k.endswith("_estimate") for k in exp)
    if name == "E2":   # thruster lag: produced thrust differs from the command
        st = exp["leader_state"]
        assert not np.allclose(st["thrust_cmd_1"], st["thrust_applied_1"])
    for fmt in ("csv", "parquet", "mat"):
        res = _cli("export", str(mcap), "--format", fmt, "--out", str(tmp_path / fmt))
        assert res.exit_code == 0, res.output
    for table, cols in exp.items():
        got_csv = _read_csv(tmp_path / "csv" / f"{table}.csv")
        got_pq = pq.read_table(tmp_path / "parquet" / f"{table}.parquet").to_pydict()
        for c, want in cols.items():
            _assert_equal([_csv_value(s, want.dtype) for s in got_csv[c]], want, f"csv {table}.{c}")
            _assert_equal(got_pq[c], want, f"parquet {table}.{c}")
    meta = pq.read_schema(tmp_path / "parquet" / "leader_state.parquet").metadata
    assert meta[b"scenario"].decode() == name

    mat = scipy.io.loadmat(tmp_path / "mat" / "run.mat", squeeze_me=False, struct_as_record=False)
    assert {"vessels", "events", "kpis", "metadata"} <= set(mat)

    def field(obj, name):
        return getattr(obj[0, 0], name)

    for v in rec.states:
        ves = field(mat["vessels"], matlab_name(v))
        assert field(ves, "name")[0] == v
        for part in ("state", "control", "estimate"):
            cols = exp.get(f"{v}_{part}")
            if cols is None:
                assert part not in ves[0, 0]._fieldnames
                continue
            tab = field(ves, part)
            for c, want in cols.items():
                got = field(tab, matlab_name(c))
                if want.dtype == object:
                    got = [x[0] if x.size else "" for x in got.ravel()]
                else:
                    assert got.shape == (len(want), 1), (c, got.shape)
                _assert_equal(np.asarray(got, dtype=object if want.dtype == object else None).ravel(), want,
                              f"mat {v}.{part}.{c}")
    ev = field(mat["events"], "t").ravel()
    _assert_equal(ev, exp["events"]["t"], "mat events.t")
    kp = rec.json_messages["/kpis"][-1]
    assert math.isclose(float(field(field(field(mat["kpis"], "vessels"), "leader"), "control_rmse").squeeze()),
                        kp["vessels"]["leader"]["control_rmse"], rel_tol=0, abs_tol=1e-12)

    def names(obj, path="") -> list[str]:           # every struct field name in the file
        out = []
        if isinstance(obj, np.ndarray) and obj.dtype == object:
            for x in obj.ravel():
                out += names(x, path)
        elif hasattr(obj, "_fieldnames"):
            for f in obj._fieldnames:
                out.append(f"{path}{f}")
                out += names(getattr(obj, f), f"{path}{f}.")
        return out

    all_names = [k for k in mat if not k.startswith("__")] + names(mat["vessels"]) + names(mat["kpis"])
    for n in all_names:
        assert MATLAB_IDENT.match(n.rsplit(".", 1)[-1]), n

    # the KPI table holds every KPI of the log
    kcsv = _read_csv(tmp_path / "csv" / "kpis.csv")
    flat = flatten(kp)
    assert kcsv["key"] == list(flat)
    for key, val, text in zip(kcsv["key"], kcsv["value"], kcsv["text"]):
        want = flat[key]
        if isinstance(want, (int, float)) and not isinstance(want, bool):
            assert float(val) == float(want), key
        else:
            assert text == ("" if want is None else (json.dumps(want) if isinstance(want, bool) else str(want)))


def test_matlab_names():
    taken: set[str] = set()
    assert matlab_name("leader", taken) == "leader"
    assert matlab_name("leader", taken) == "leader_1"
    assert matlab_name("1st-boat") == "x1st_boat"
    assert matlab_name("end") == "end_"
    assert matlab_name("_private") == "x_private"
    long = matlab_name("a" * 80, taken)
    assert len(long) == 63 and matlab_name("a" * 80, taken) == "a" * 61 + "_1"
    for n in ("leader", "x1st_boat", "end_", long):
        assert MATLAB_IDENT.match(n)


def test_export_refuses_what_is_not_a_run_log(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap")
    res = _cli("export", str(bad), "--format", "csv", "--out", str(tmp_path / "o"))
    assert res.exit_code == 2 and "not an MCAP file" in res.stderr
    res = _cli("export", str(tmp_path / "missing.mcap"), "--format", "mat")
    assert res.exit_code == 2 and "no such file" in res.stderr
    assert not (tmp_path / "o").exists()
