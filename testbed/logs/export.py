"""Export a run log (run.mcap) to tables for pandas and MATLAB: CSV, Parquet or a .mat file.

Tables (NED, SI; ``t`` is simulated time in s), read with :func:`testbed.logs.log_reader.read_run`:

* ``<vessel>_state`` at the log rate (/<vessel>/state, /thrust, /thrust_applied): ``t, x, y,
  psi, u, v, r`` (the plant's true state), ``thrust_cmd_1..4`` (thrust commanded at the
  actuators, N) and ``thrust_applied_1..4`` (force the thrusters produced, N; absent in logs
  written before it was logged);
* ``<vessel>_control`` per control instant: ``ref_x, ref_y, ref_psi`` (the reference the
  controller was given for the next instant, p_d(k+1|k): row 1 of /<vessel>/reference),
  ``global_ref_x, global_ref_y, global_ref_psi`` (p~(k+1|k)), ``pred_x, pred_y`` (the
  vessel's own prediction for the next instant), ``position_error, heading_error,
  heading_reference, guidance_error`` (/<vessel>/error, the KPI terms) and per solver
  component ``<component>_solve_time_ms, _iterations, _status, _fallback, _failed`` (the last two
  flags: a fallback command was used, the solve failed);
* ``<vessel>_estimate`` (only with sensors on): the agent's EKF estimate ``t, x, y, psi, u,
  v, r, position_sigma, own_margin`` (the planner's margin for its own position uncertainty);
* ``events``: ``t, level, name, message``;
* ``kpis``: ``key`` (dotted, e.g. ``vessels.leader.control_rmse``), ``value`` (number, NaN if
  not numeric) and ``text`` (the value as text).

Formats: ``csv`` (one file per table, floats written with Python's shortest round-trip
repr so they read back bit for bit, NaN as ``NaN``, booleans ``true``/``false``), ``parquet``
(one file per table, the run's metadata in the file's key/value metadata), ``mat`` (one
``<log name>.mat`` via :func:`scipy.io.savemat`: ``vessels.<name>.state.x`` etc. as column
vectors, ``events`` and ``metadata`` structs and ``kpis`` as a nested struct; every name made
a valid MATLAB identifier: letters, digits, underscores, a letter first, at most 63 chars).
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from testbed.errors import TestbedError
from testbed.logs.log_reader import RunRecord, read_run

__all__ = ["FORMATS", "ExportError", "run_tables", "export_run", "matlab_name", "flatten"]

FORMATS = ("csv", "parquet", "mat")
STATE_FIELDS = ("x", "y", "psi", "u", "v", "r")
MATLAB_NAME_MAX = 63
_MATLAB_KEYWORDS = {"break", "case", "catch", "classdef", "continue", "else", "elseif", "end", "for",
                    "function", "global", "if", "otherwise", "parfor", "persistent", "return", "spmd",
                    "switch", "try", "while"}


class ExportError(TestbedError):
    """The log cannot be exported (not a run log, no vessels)."""


def matlab_name(name: str, taken: set[str] | None = None) -> str:
    """A valid MATLAB identifier for ``name`` (unique among ``taken``, which it joins)."""
    s = re.sub(r"[^A-Za-z0-9_]", "_", str(name))
    if not s or not s[0].isalpha():
        s = "x" + s
    if s in _MATLAB_KEYWORDS:
        s += "_"
    s = s[:MATLAB_NAME_MAX]
    if taken is not None:
        base, k = s, 1
        while s in taken:
            suffix = f"_{k}"
            s = base[:MATLAB_NAME_MAX - len(suffix)] + suffix
            k += 1
        taken.add(s)
    return s


def _num(v) -> float:
    if v is None or isinstance(v, (str, bool)):
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _row(horizon: Mapping | None, names, i: int) -> list[float]:
    """Element i (or the last one) of a logged horizon {name: [...]}; NaN when absent."""
    if not horizon:
        return [math.nan] * len(names)
    out = []
    for n in names:
        col = horizon.get(n) or []
        out.append(_num(col[min(i, len(col) - 1)]) if col else math.nan)
    return out


def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts/lists -> {dotted key: scalar}."""
    out: dict[str, Any] = {}
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            out.update(flatten(v, f"{prefix}{k}."))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            out.update(flatten(v, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = obj
    return out


def run_tables(rec: RunRecord) -> dict[str, dict[str, np.ndarray]]:
    """The export's tables (module docstring): name -> {column -> (N,) array}; float64
    columns for numbers, object arrays of str for text, bool for flags."""
    if not rec.states:
        raise ExportError(f"{rec.path}: no vessel states (/<vessel>/state): not a testbed run log")
    jm = rec.json_messages
    tables: dict[str, dict[str, np.ndarray]] = {}
    for v, st in rec.states.items():
        t = st["t"]
        cols = {"t": t, **{k: st[k] for k in STATE_FIELDS}}
        th = rec.thrust.get(v)
        if th is not None and len(th["t"]):
            if len(th["t"]) != len(t) or not np.array_equal(th["t"], t):
                raise ExportError(f"{rec.path}: /{v}/thrust is not logged with /{v}/state")
            for i in range(th["u"].shape[1]):
                cols[f"thrust_cmd_{i + 1}"] = th["u"][:, i]
        ap = jm.get(f"/{v}/thrust_applied", [])
        if ap:
            n = max(sum(1 for k in m if k.startswith("u") and k[1:].isdigit()) for m in ap)
            ta = np.array([m["t"] for m in ap], dtype=float)
            if len(ta) != len(t) or not np.array_equal(ta, t):
                raise ExportError(f"{rec.path}: /{v}/thrust_applied is not logged with /{v}/state")
            for i in range(1, n + 1):
                cols[f"thrust_applied_{i}"] = np.array([_num(m.get(f"u{i}")) for m in ap], dtype=float)
        tables[f"{v}_state"] = cols

        refs = jm.get(f"/{v}/reference", [])
        if refs:
            tc = np.array([m["t"] for m in refs], dtype=float)
            rows = [_row(m.get("reference"), ("x", "y", "psi"), 1) + _row(m.get("global_reference"), ("x", "y", "psi"), 1)
                    + _row(m.get("predicted"), ("x", "y"), 1) for m in refs]
            arr = np.array(rows, dtype=float).reshape(len(refs), 8)
            ctl = {"t": tc}
            for j, name in enumerate(("ref_x", "ref_y", "ref_psi", "global_ref_x", "global_ref_y",
                                      "global_ref_psi", "pred_x", "pred_y")):
                ctl[name] = arr[:, j]
            index = {float(x): k for k, x in enumerate(tc)}

            def aligned(msgs, field, kind=float):
                if kind is float:
                    out = np.full(len(tc), np.nan)
                elif kind is bool:
                    out = np.zeros(len(tc), dtype=bool)
                else:
                    out = np.array([""] * len(tc), dtype=object)
                for m in msgs:
                    k = index.get(float(m["t"]))
                    if k is None:
                        continue
                    val = m.get(field)
                    if kind is float:
                        out[k] = _num(val)
                    elif kind is bool:
                        out[k] = bool(val)
                    else:
                        out[k] = "" if val is None else str(val)
                return out

            err = jm.get(f"/{v}/error", [])
            if err:
                for f in ("position_error", "heading_error", "heading_reference", "guidance_error"):
                    ctl[f] = aligned(err, f)
            pre = f"/{v}/solver/"
            for topic in rec.topics:
                if topic.startswith(pre) and rec.schema_names.get(topic) == "testbed.SolverDiagnostics":
                    comp = topic[len(pre):]
                    msgs = jm.get(topic, [])
                    ctl[f"{comp}_solve_time_ms"] = aligned(msgs, "solve_time_ms")
                    ctl[f"{comp}_iterations"] = aligned(msgs, "iterations")
                    ctl[f"{comp}_status"] = aligned(msgs, "status", str)
                    ctl[f"{comp}_fallback"] = aligned(msgs, "fallback", bool)
                    ctl[f"{comp}_failed"] = aligned(msgs, "failed", bool)
            tables[f"{v}_control"] = ctl

        est = jm.get(f"/{v}/estimate", [])
        if est:
            tables[f"{v}_estimate"] = {k: np.array([_num(m.get(k)) for m in est], dtype=float)
                                       for k in ("t", *STATE_FIELDS, "position_sigma", "own_margin")}
    ev = rec.events
    tables["events"] = {"t": np.array([e.t for e in ev], dtype=float),
                        "level": np.array([e.level for e in ev], dtype=object),
                        "name": np.array([e.name for e in ev], dtype=object),
                        "message": np.array([e.message for e in ev], dtype=object)}
    kp = jm.get("/kpis", [])
    flat = flatten(kp[-1]) if kp else {}
    tables["kpis"] = {"key": np.array(list(flat), dtype=object),
                      "value": np.array([_num(x) for x in flat.values()], dtype=float),
                      "text": np.array(["" if x is None else (json.dumps(x) if isinstance(x, bool) else str(x))
                                        for x in flat.values()], dtype=object)}
    return tables


def _file_stem(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def _csv_cell(x) -> str:
    if isinstance(x, (bool, np.bool_)):
        return "true" if x else "false"
    if isinstance(x, (float, np.floating)):
        f = float(x)
        if math.isnan(f):
            return "NaN"
        if math.isinf(f):
            return "Inf" if f > 0 else "-Inf"
        return repr(f)
    return str(x)


def _write_csv(cols: Mapping[str, np.ndarray], path: Path) -> None:
    names = list(cols)
    n = len(next(iter(cols.values()))) if cols else 0
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(names)
        for i in range(n):
            w.writerow([_csv_cell(cols[c][i]) for c in names])


def _write_parquet(cols: Mapping[str, np.ndarray], path: Path, metadata: Mapping[str, str]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = {}
    for c, a in cols.items():
        if a.dtype == object:
            arrays[c] = pa.array([str(x) for x in a], type=pa.string())
        elif a.dtype == bool:
            arrays[c] = pa.array(a, type=pa.bool_())
        else:
            arrays[c] = pa.array(np.asarray(a, dtype=np.float64), type=pa.float64())
    table = pa.table(arrays) if arrays else pa.table({})
    table = table.replace_schema_metadata({str(k): str(v) for k, v in metadata.items()})
    pq.write_table(table, path)


def _mat_value(x):
    if isinstance(x, Mapping):
        taken: set[str] = set()
        return {matlab_name(k, taken): _mat_value(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        if x and all(isinstance(e, (int, float)) and not isinstance(e, bool) for e in x):
            return np.array(x, dtype=float)
        cell = np.empty((len(x),), dtype=object)
        for i, e in enumerate(x):
            cell[i] = _mat_value(e)
        return cell
    if x is None:
        return np.nan
    if isinstance(x, bool):
        return np.bool_(x)
    return x


def _mat_column(a: np.ndarray):
    if a.dtype == object:
        cell = np.empty((len(a), 1), dtype=object)
        for i, s in enumerate(a):
            cell[i, 0] = str(s)
        return cell
    return np.asarray(a).reshape(-1, 1)


def _mat_dict(rec: RunRecord, tables, metadata) -> dict:
    vessels: dict[str, dict] = {}
    taken: set[str] = set()
    for v in rec.states:
        key = matlab_name(v, taken)
        entry: dict[str, Any] = {"name": v}
        for part in ("state", "control", "estimate"):
            cols = tables.get(f"{v}_{part}")
            if cols is not None:
                ctaken: set[str] = set()
                entry[part] = {matlab_name(c, ctaken): _mat_column(a) for c, a in cols.items()}
        vessels[key] = entry
    ev = tables["events"]
    kp = rec.json_messages.get("/kpis", [])
    return {"vessels": vessels,
            "events": {c: _mat_column(a) for c, a in ev.items()},
            "kpis": _mat_value(kp[-1]) if kp else {},
            "metadata": {matlab_name(k, set()): str(v) for k, v in metadata.items()}}


def _metadata(rec: RunRecord) -> dict[str, str]:
    md = {k: v for k, v in rec.metadata.items() if k in ("scenario", "seed", "git_commit")}
    md["source_log"] = rec.path.name
    md["complete"] = "true" if rec.complete else "false"
    return md


def export_run(mcap: str | Path, fmt: str, out_dir: str | Path) -> list[Path]:
    """Export ``mcap`` into ``out_dir`` in format ``fmt`` (csv, parquet, mat); returns the
    files written. Raises :class:`ExportError` for a log that is not a run log."""
    if fmt not in FORMATS:
        raise ExportError(f"format {fmt!r}: allowed {', '.join(FORMATS)}")
    mcap = Path(mcap)
    try:
        rec = read_run(mcap)
    except OSError as exc:
        raise ExportError(f"{mcap}: cannot read: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise ExportError(str(exc)) from None
    tables = run_tables(rec)
    meta = _metadata(rec)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    if fmt == "mat":
        import scipy.io

        path = out_dir / f"{_file_stem(mcap.stem)}.mat"
        scipy.io.savemat(path, _mat_dict(rec, tables, meta), long_field_names=True, do_compression=True,
                         oned_as="column")
        return [path]
    for name, cols in tables.items():
        path = out_dir / f"{_file_stem(name)}.{fmt}"
        if fmt == "csv":
            _write_csv(cols, path)
        else:
            _write_parquet(cols, path, meta)
        written.append(path)
    path = out_dir / "metadata.json"
    path.write_text(json.dumps(meta, indent=2) + "\n")
    written.append(path)
    return written
