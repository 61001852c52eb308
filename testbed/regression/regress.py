"""Regression set: short runs of the scenarios compared against committed baselines.

The set is ``scenarios/regression/set.yaml`` (entries: name, scenario, overrides); each
entry's baseline is ``scenarios/regression/baselines/<name>.json`` (format in
``scenarios/regression/README.md``). :func:`regress` runs the set sequentially, compares
every KPI against its baseline with the tolerance and direction stored in the baseline,
compares the vessels' positions at 1 Hz, prints a table of what changed, writes
``out_dir/summary.md`` and returns a :class:`RegressionReport` whose ``exit_code`` is
non-zero on any regression, missing baseline, refused baseline or failed run.

Timing-dependent figures (wall time, solve times, missed deadlines) are *advisory*: they
are reported, and a median solve time more than 5x its baseline is flagged "slower", but
they never fail the comparison.

Baselines made with a different MuJoCo, CasADi, OSQP or HiGHS version are refused (the
numbers would not be comparable); regenerate them with ``testbed regress --update``.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import fnmatch
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Optional

import numpy as np
import yaml

from testbed import resources
from testbed.errors import TestbedError, load_yaml

FORMAT = "roboat-regression-baseline/1"
VERSION_PACKAGES = ("mujoco", "casadi", "osqp", "highspy", "numpy", "scipy", "dm-control")
STRICT_VERSION_PACKAGES = ("mujoco", "casadi", "osqp", "highspy")
DIRECTIONS = ("lower_is_better", "higher_is_better", "must_be_zero", "equal", "two_sided")
REGENERATE_HINT = ("regenerate the baselines with `testbed regress --update` (check the diff it "
                   "prints, then commit scenarios/regression/baselines/)")

# Outputs every regression run uses (plots and videos cost time; the MCAP is kept for artifacts).
FORCED_OVERRIDES = ("outputs.mcap=true", "outputs.plots=false", "outputs.video=false")

# Default tolerance per metric pattern (fnmatch on the dotted metric name); the first match
# wins. set.yaml may prepend its own patterns (``tolerances:`` at the top or per entry).
DEFAULT_TOLERANCES: list[tuple[str, dict]] = [
    ("status", {"direction": "equal"}),
    ("sim_time_s", {"direction": "two_sided", "abs_tol": 1e-6}),
    ("vessel_contacts", {"direction": "must_be_zero"}),
    ("wall_contacts", {"direction": "must_be_zero"}),
    ("obstacle_contacts", {"direction": "must_be_zero"}),
    ("min_separation", {"direction": "higher_is_better", "rel_tol": 0.05, "abs_tol": 0.05, "floor": "d_safe"}),
    ("min_clearance", {"direction": "higher_is_better", "rel_tol": 0.05, "abs_tol": 0.05}),
    ("missed_deadlines", {"direction": "lower_is_better", "abs_tol": 2, "advisory": True}),
    ("vessels.*.guidance_rmse", {"direction": "lower_is_better", "rel_tol": 0.10, "abs_tol": 0.02}),
    ("vessels.*.control_rmse", {"direction": "lower_is_better", "rel_tol": 0.10, "abs_tol": 0.02}),
    ("vessels.*.heading_rmse", {"direction": "lower_is_better", "rel_tol": 0.10, "abs_tol": 0.01}),
    ("vessels.*.thrust_effort", {"direction": "lower_is_better", "rel_tol": 0.10, "abs_tol": 1.0}),
    ("vessels.*.thrust_change", {"direction": "lower_is_better", "rel_tol": 0.15, "abs_tol": 1.0}),
    ("solver.*.failures", {"direction": "lower_is_better", "abs_tol": 0}),
    ("solver.*.fallbacks", {"direction": "lower_is_better", "abs_tol": 0}),
    ("solver.*.calls", {"direction": "equal"}),
    ("solver.*.median_ms", {"direction": "lower_is_better", "rel_tol": 4.0, "abs_tol": 20.0, "advisory": True}),
]
DEFAULT_POSITION_TOL_M = 0.5
TRACE_RATE_HZ = 1.0
# Reported, never compared.
INFO_KEYS = ("wall_time_s", "real_time_factor")
INFO_SOLVER_KEYS = ("p99_ms", "max_ms")


class RegressionError(TestbedError):
    """Bad set file or unknown entry name (the CLI turns it into exit code 2)."""


# --------------------------------------------------------------------------------------
# paths and the set

def regression_dir() -> Path:
    return resources.scenarios_dir() / "regression"


def default_set_file() -> Path:
    return regression_dir() / "set.yaml"


def default_baseline_dir() -> Path:
    return regression_dir() / "baselines"


@dataclasses.dataclass(frozen=True)
class Entry:
    name: str
    scenario: str
    overrides: tuple[str, ...] = ()
    tolerances: tuple[tuple[str, dict], ...] = ()
    position_tol_m: float = DEFAULT_POSITION_TOL_M

    def all_overrides(self) -> list[str]:
        return [*self.overrides, *FORCED_OVERRIDES]


def _tol_list(obj, where: str) -> list[tuple[str, dict]]:
    if obj is None:
        return []
    if not isinstance(obj, dict):
        raise RegressionError(f"{where}: tolerances must be a mapping 'metric pattern: {{...}}'")
    out = []
    for pat, spec in obj.items():
        if not isinstance(spec, dict):
            raise RegressionError(f"{where}: tolerances.{pat}: expected a mapping")
        bad = set(spec) - {"direction", "rel_tol", "abs_tol", "floor", "advisory"}
        if bad:
            raise RegressionError(f"{where}: tolerances.{pat}: unknown field(s) {sorted(bad)}")
        if "direction" in spec and spec["direction"] not in DIRECTIONS:
            raise RegressionError(f"{where}: tolerances.{pat}.direction: one of {', '.join(DIRECTIONS)}")
        out.append((str(pat), dict(spec)))
    return out


def load_set(path: Path | None = None) -> list[Entry]:
    """Entries of the regression set file (defaults' overrides first, then the entry's)."""
    path = Path(path or default_set_file())
    data = load_yaml(path, RegressionError, "the regression set")
    if not isinstance(data, dict) or not isinstance(data.get("entries"), list):
        raise RegressionError(f"{path}: expected a mapping with an 'entries' list")
    defaults = data.get("defaults") or {}
    d_over = [str(o) for o in defaults.get("overrides", [])]
    d_tol = _tol_list(defaults.get("tolerances"), f"{path}: defaults")
    d_pos = float(defaults.get("position_tol_m", DEFAULT_POSITION_TOL_M))
    out, seen = [], set()
    for i, e in enumerate(data["entries"]):
        where = f"{path}: entries.{i}"
        if not isinstance(e, dict) or "name" not in e:
            raise RegressionError(f"{where}: expected a mapping with 'name'")
        bad = set(e) - {"name", "scenario", "overrides", "tolerances", "position_tol_m", "note"}
        if bad:
            raise RegressionError(f"{where}: unknown field(s) {sorted(bad)}")
        name = str(e["name"])
        if name in seen:
            raise RegressionError(f"{where}: duplicate name '{name}'")
        seen.add(name)
        out.append(Entry(name=name, scenario=str(e.get("scenario", name)),
                         overrides=tuple(d_over + [str(o) for o in e.get("overrides", [])]),
                         tolerances=tuple(_tol_list(e.get("tolerances"), where) + d_tol),
                         position_tol_m=float(e.get("position_tol_m", d_pos))))
    return out


# --------------------------------------------------------------------------------------
# versions

def current_versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for p in VERSION_PACKAGES:
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            out[p] = "not installed"
    return out


def check_versions(baseline: dict, current: dict[str, str] | None = None, *,
                   source: str = "baseline") -> tuple[Optional[str], list[str]]:
    """(refusal message or None, warnings). Refused when a strict package differs."""
    current = current or current_versions()
    old = baseline.get("versions") or {}
    diff = [p for p in STRICT_VERSION_PACKAGES if old.get(p) != current.get(p)]
    warnings = [f"{p} {old.get(p, '?')} -> {current.get(p, '?')}"
                for p in VERSION_PACKAGES if p not in STRICT_VERSION_PACKAGES and old.get(p) != current.get(p)]
    if diff:
        what = ", ".join(f"{p} {old.get(p, 'unknown')} (this environment: {current.get(p, 'unknown')})"
                         for p in diff)
        return (f"{source} was made with {what}; results are not comparable across pinned solver/"
                f"physics versions. Refusing to compare: {REGENERATE_HINT}."), warnings
    return None, warnings


# --------------------------------------------------------------------------------------
# baselines

def _num(v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    return v


def flatten_kpis(k: dict) -> dict[str, Any]:
    """Comparable metrics of a kpis.json dict, by dotted name."""
    out: dict[str, Any] = {}
    for key in ("status", "sim_time_s", "min_separation", "min_clearance", "vessel_contacts",
                "wall_contacts", "obstacle_contacts", "missed_deadlines"):
        if key in k:
            out[key] = _num(k[key])
    for v, vals in sorted((k.get("vessels") or {}).items()):
        for m, x in vals.items():
            out[f"vessels.{v}.{m}"] = _num(x)
    for c, st in sorted((k.get("solver") or {}).items()):
        for m in ("failures", "fallbacks", "calls", "median_ms"):
            if m in st:
                out[f"solver.{c}.{m}"] = _num(st[m])
    return out


def info_kpis(k: dict) -> dict[str, Any]:
    out = {key: _num(k[key]) for key in INFO_KEYS if key in k}
    for c, st in sorted((k.get("solver") or {}).items()):
        for m in INFO_SOLVER_KEYS:
            if m in st:
                out[f"solver.{c}.{m}"] = _num(st[m])
    return out


def tolerance_for(metric: str, patterns: Iterable[tuple[str, dict]] = ()) -> dict:
    for pat, spec in [*patterns, *DEFAULT_TOLERANCES]:
        if fnmatch.fnmatchcase(metric, pat):
            return dict(spec)
    return {"direction": "two_sided", "rel_tol": 0.10, "abs_tol": 0.0}


def subsample_positions(traces: dict, rate_hz: float = TRACE_RATE_HZ) -> dict[str, dict[str, list]]:
    """Positions (x, y, NED, m) of each vessel at ``rate_hz`` from run.traces (10 Hz)."""
    out = {}
    for v, tr in traces.items():
        t = np.asarray(tr["t"], dtype=float)
        eta = np.asarray(tr["eta"], dtype=float).reshape(len(t), -1)
        k = t * rate_hz
        sel = np.nonzero(np.abs(k - np.round(k)) < 1e-6)[0]
        if sel.size:   # one sample per tick
            _, first = np.unique(np.round(k[sel]).astype(int), return_index=True)
            sel = sel[first]
        out[v] = {"t": [float(round(x, 9)) for x in t[sel]], "x": [float(x) for x in eta[sel, 0]],
                  "y": [float(x) for x in eta[sel, 1]]}
    return out


def make_baseline(entry: Entry, kpis: dict, traces: dict, *, versions: dict | None = None,
                  git_commit: str | None = None) -> dict:
    """Baseline dict (the JSON file's content) from one run's kpis and traces."""
    metrics = {}
    notes = []
    for name, value in flatten_kpis(kpis).items():
        spec = tolerance_for(name, entry.tolerances)
        if spec.get("floor") == "d_safe":
            spec["floor"] = _num(kpis.get("d_safe"))
        if spec.get("floor") is not None and isinstance(value, (int, float)) and value < spec["floor"]:
            notes.append(f"{name}: baseline {value:.4g} is below its floor {spec['floor']}; floor dropped")
            spec.pop("floor")
        if spec.get("direction") == "must_be_zero" and value not in (0, None):
            notes.append(f"{name}: baseline is {value}, not zero; compared as lower_is_better")
            spec = {"direction": "lower_is_better", "abs_tol": 0}
        metrics[name] = {"value": value, **spec}
    return {
        "format": FORMAT,
        "name": entry.name,
        "scenario": entry.scenario,
        "overrides": list(entry.overrides),
        "seed": kpis.get("seed"),
        "created": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "git_commit": git_commit if git_commit is not None else _git_commit(),
        "versions": versions or current_versions(),
        "notes": notes,
        "metrics": metrics,
        "info": info_kpis(kpis),
        "traces": {"rate_hz": TRACE_RATE_HZ, "position_tol_m": entry.position_tol_m,
                   "vessels": subsample_positions(traces)},
    }


def _git_commit() -> str:
    try:
        from testbed.sim.runner import _git_commit as gc
        return gc()
    except Exception:
        return "unknown"


def _dump_json(obj, indent: int = 0) -> str:
    """JSON with lists of scalars on one line (traces stay readable in a diff)."""
    pad, pad1 = "  " * indent, "  " * (indent + 1)
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        if all(not isinstance(v, (dict, list, tuple)) for v in obj.values()):
            flat = "{" + ", ".join(f"{json.dumps(str(k))}: {json.dumps(_num(v), allow_nan=False)}"
                                   for k, v in obj.items()) + "}"
            if len(flat) + len(pad) <= 150:      # one metric per line
                return flat
        items = [f"{pad1}{json.dumps(str(k))}: {_dump_json(v, indent + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, (list, tuple)):
        if all(not isinstance(x, (dict, list, tuple)) for x in obj):
            return "[" + ", ".join(json.dumps(_num(x), allow_nan=False) for x in obj) + "]"
        return "[\n" + ",\n".join(pad1 + _dump_json(x, indent + 1) for x in obj) + "\n" + pad + "]"
    return json.dumps(_num(obj), allow_nan=False)


def write_baseline(path: Path, baseline: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(_dump_json(baseline) + "\n")
    os.replace(tmp, path)


def read_baseline(path: Path) -> dict:
    data = json.loads(Path(path).read_text())
    if data.get("format") != FORMAT:
        raise RegressionError(f"{path}: not a baseline of format {FORMAT} (found {data.get('format')!r}); "
                              f"{REGENERATE_HINT}")
    return data


# --------------------------------------------------------------------------------------
# comparison

@dataclasses.dataclass
class Row:
    metric: str
    baseline: Any
    now: Any
    change: str
    tolerance: str
    verdict: str          # same | pass | improved | slower | FAIL | new | removed
    advisory: bool = False  # timing-dependent: reported, never fails, ignored by `identical`

    @property
    def failed(self) -> bool:
        return self.verdict == "FAIL"


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}" if v != 0 else "0"
    return str(v)


def _change(base, now) -> str:
    if not isinstance(base, (int, float)) or not isinstance(now, (int, float)) or isinstance(base, bool):
        return "" if base == now else "changed"
    d = now - base
    if d == 0:
        return "0"
    if isinstance(base, int) and isinstance(now, int):
        return f"{d:+d}"
    rel = f" ({d / abs(base) * 100:+.1f}%)" if abs(base) >= 1e-6 else ""
    return f"{d:+.3g}{rel}"


def _tol_text(spec: dict) -> str:
    d = spec.get("direction", "two_sided")
    parts = []
    if d in ("lower_is_better", "higher_is_better", "two_sided"):
        rel, ab = spec.get("rel_tol", 0), spec.get("abs_tol", 0)
        bits = []
        if rel:
            bits.append(f"{rel * 100:g}%")
        if ab or not rel:
            bits.append(f"{ab:g}")
        arrow = {"lower_is_better": "<= +", "higher_is_better": ">= -", "two_sided": "+/-"}[d]
        parts.append(arrow + " max(" + ", ".join(bits) + ")" if len(bits) > 1 else arrow + bits[0])
    elif d == "must_be_zero":
        parts.append("== 0")
    elif d == "equal":
        parts.append("== baseline")
    if spec.get("floor") is not None:
        parts.append(f"floor {spec['floor']:g}")
    if spec.get("advisory"):
        parts.append("advisory")
    return ", ".join(parts)


def check_metric(spec: dict, now) -> tuple[str, str]:
    """(verdict, change text) of value ``now`` against a baseline metric ``spec``
    ({value, direction, rel_tol, abs_tol, floor, advisory})."""
    base = spec.get("value")
    d = spec.get("direction", "two_sided")
    if d not in DIRECTIONS:
        raise RegressionError(f"unknown direction {d!r}; one of {', '.join(DIRECTIONS)}")
    change = _change(base, now)
    bad = "slower" if spec.get("advisory") else "FAIL"
    if d == "must_be_zero":
        return ("same" if now == base else "pass") if now in (0, None) else "FAIL", change
    if d == "equal":
        return ("same", change) if now == base else ("FAIL", change)
    numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (base, now))
    if not numeric:
        if base == now:
            return "same", change
        # a metric that became undefined (NaN/None) or appeared
        return ("FAIL" if not spec.get("advisory") else "slower"), "changed"
    if now == base:
        return "same", change
    margin = max(float(spec.get("abs_tol", 0) or 0), float(spec.get("rel_tol", 0) or 0) * abs(base))
    floor = spec.get("floor")
    if d == "lower_is_better":
        if now > base + margin:
            return bad, change
        return ("improved" if now < base - margin else "pass"), change
    if d == "higher_is_better":
        if floor is not None and now < floor:
            return "FAIL", change + f" (below floor {floor:g})"
        if now < base - margin:
            return bad, change
        return ("improved" if now > base + margin else "pass"), change
    # two_sided
    return ("pass" if abs(now - base) <= margin else bad), change


@dataclasses.dataclass
class TraceRow:
    vessel: str
    max_dev_m: float | None
    at_t: float | None
    tol_m: float
    verdict: str
    note: str = ""


def compare_traces(base: dict, now: dict) -> list[TraceRow]:
    tol = float(base.get("position_tol_m", DEFAULT_POSITION_TOL_M))
    rows = []
    bv, nv = base.get("vessels", {}), now.get("vessels", {})
    for v in sorted(set(bv) | set(nv)):
        if v not in nv or v not in bv:
            rows.append(TraceRow(v, None, None, tol, "FAIL", "vessel missing in " + ("run" if v not in nv else "baseline")))
            continue
        b, n = bv[v], nv[v]
        m = min(len(b["t"]), len(n["t"]))
        note = "" if len(b["t"]) == len(n["t"]) else f"length {len(b['t'])} -> {len(n['t'])}"
        if m == 0:
            rows.append(TraceRow(v, None, None, tol, "FAIL", note or "empty trace"))
            continue
        dx = np.asarray(n["x"][:m]) - np.asarray(b["x"][:m])
        dy = np.asarray(n["y"][:m]) - np.asarray(b["y"][:m])
        dev = np.hypot(dx, dy)
        i = int(np.argmax(dev))
        mx = float(dev[i])
        if note:
            verdict = "FAIL"
        elif mx == 0.0:
            verdict = "same"
        else:
            verdict = "pass" if mx <= tol else "FAIL"
        rows.append(TraceRow(v, mx, float(b["t"][i]), tol, verdict, note))
    return rows


@dataclasses.dataclass
class ScenarioResult:
    name: str
    scenario: str
    verdict: str          # pass | FAIL | missing_baseline | refused | error | updated | new
    rows: list[Row] = dataclasses.field(default_factory=list)
    trace_rows: list[TraceRow] = dataclasses.field(default_factory=list)
    messages: list[str] = dataclasses.field(default_factory=list)
    info: dict = dataclasses.field(default_factory=dict)
    baseline_info: dict = dataclasses.field(default_factory=dict)
    wall_time_s: float = 0.0
    cpu_time_s: float = 0.0
    run_dir: Path | None = None
    artifacts: list[str] = dataclasses.field(default_factory=list)

    @property
    def failed(self) -> bool:
        return self.verdict in ("FAIL", "missing_baseline", "refused", "error")

    @property
    def identical(self) -> bool | None:
        """True when every compared metric (timing-dependent ones aside) and every trace
        sample equal the baseline exactly."""
        if not self.rows and not self.trace_rows:
            return None
        return all(r.verdict == "same" for r in self.rows if not r.advisory) and all(t.verdict == "same" for t in self.trace_rows)


def compare(baseline: dict, candidate: dict, *, check_version: bool = True,
            versions: dict | None = None) -> ScenarioResult:
    """Compare ``candidate`` (a baseline-format dict made from the new run) against
    ``baseline``, using the tolerances recorded in ``baseline``."""
    res = ScenarioResult(baseline.get("name", "?"), baseline.get("scenario", "?"), "pass",
                         info=candidate.get("info", {}), baseline_info=baseline.get("info", {}))
    if check_version:
        refusal, warns = check_versions(baseline, versions or candidate.get("versions"),
                                        source=f"baseline '{res.name}'")
        res.messages += [f"version differs (not refused): {w}" for w in warns]
        if refusal:
            res.verdict = "refused"
            res.messages.insert(0, refusal)
            return res
    if list(baseline.get("overrides", [])) != list(candidate.get("overrides", [])):
        res.messages.append("the set entry's overrides changed since the baseline was made: "
                            f"{baseline.get('overrides')} -> {candidate.get('overrides')}")
    bm, nm = baseline.get("metrics", {}), candidate.get("metrics", {})
    for name in list(bm) + [n for n in nm if n not in bm]:
        if name not in nm:
            res.rows.append(Row(name, bm[name].get("value"), None, "", _tol_text(bm[name]),
                                "removed" if bm[name].get("advisory") else "FAIL",
                                bool(bm[name].get("advisory"))))
            continue
        if name not in bm:
            res.rows.append(Row(name, None, nm[name].get("value"), "", "", "new",
                                bool(nm[name].get("advisory"))))
            continue
        verdict, change = check_metric(bm[name], nm[name].get("value"))
        res.rows.append(Row(name, bm[name].get("value"), nm[name].get("value"), change,
                            _tol_text(bm[name]), verdict, bool(bm[name].get("advisory"))))
    res.trace_rows = compare_traces(baseline.get("traces", {}), candidate.get("traces", {}))
    if any(r.failed for r in res.rows) or any(t.verdict == "FAIL" for t in res.trace_rows):
        res.verdict = "FAIL"
    return res


# --------------------------------------------------------------------------------------
# tables

def _table(header: list[str], rows: list[list[str]], markdown: bool) -> str:
    if markdown:
        out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
        out += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
        return "\n".join(out)
    w = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    line = lambda cells: "  ".join(c.ljust(w[i]) for i, c in enumerate(cells)).rstrip()
    return "\n".join([line(header), line(["-" * x for x in w]), *(line(r) for r in rows)])


def format_result(res: ScenarioResult, *, markdown: bool = False, all_rows: bool = False) -> str:
    """The readable table of one scenario: rows that changed or failed (all with all_rows)."""
    title = f"{res.name} ({res.scenario}): {res.verdict}"
    if res.identical:
        title += " (identical to baseline)"
    out = [("### " if markdown else "") + title]
    for m in res.messages:
        out.append(("- " if markdown else "  ") + m)
    # changed rows; timing rows only when flagged "slower" (they always differ a little)
    rows = [r for r in res.rows if all_rows or (r.verdict != "same" and (not r.advisory or r.verdict == "slower"))]
    if rows:
        out.append(_table(["metric", "baseline", "now", "change", "tolerance", "verdict"],
                          [[r.metric, _fmt(r.baseline), _fmt(r.now), r.change, r.tolerance, r.verdict]
                           for r in rows], markdown))
    trows = [t for t in res.trace_rows if all_rows or t.verdict != "same"]
    if trows:
        out.append("")
        out.append(_table(["positions (1 Hz)", "max deviation m", "at t s", "tolerance m", "verdict"],
                          [[t.vessel, _fmt(t.max_dev_m), _fmt(t.at_t), f"{t.tol_m:g}",
                            t.verdict + (f" ({t.note})" if t.note else "")] for t in trows], markdown))
    return "\n".join(out)


# --------------------------------------------------------------------------------------
# the run

@dataclasses.dataclass
class RegressionReport:
    results: list[ScenarioResult]
    update: bool
    wall_time_s: float
    summary_path: Path | None
    stale_baselines: list[str] = dataclasses.field(default_factory=list)

    @property
    def exit_code(self) -> int:
        return 1 if any(r.failed for r in self.results) else 0

    @property
    def failed(self) -> list[ScenarioResult]:
        return [r for r in self.results if r.failed]


def run_entry(entry: Entry, out_dir: Path):
    """Run one set entry into ``out_dir`` (run.mcap, kpis.json) -> RunResult."""
    from testbed.sim.runner import run_scenario
    from testbed.scenario.schema import load

    sc, text = load(entry.scenario, entry.all_overrides())
    return run_scenario(sc, text, out_dir, progress=False)


def _select(entries: list[Entry], only) -> list[Entry]:
    if only is None:
        return entries
    names = [s.strip() for s in (only.split(",") if isinstance(only, str) else only) if s.strip()]
    known = {e.name: e for e in entries}
    if not names:
        raise RegressionError(f"--only {only!r}: no entry named; the set has: {', '.join(known)}")
    bad = [n for n in names if n not in known]
    if bad:
        raise RegressionError(f"unknown regression entry {', '.join(bad)}; the set has: {', '.join(known)}")
    return [known[n] for n in names]


def render_artifacts(res: ScenarioResult, artifacts_dir: Path, *, video: bool = True,
                     timeout: float = 600) -> None:
    """Copy the failing run's run.mcap (and kpis.json) to artifacts_dir/<name>/ and render
    a short video there in a subprocess (a crash or hang of the renderer cannot take the
    regression result with it). Errors are recorded in ``res.artifacts``, never raised."""
    dest = Path(artifacts_dir) / res.name
    try:
        dest.mkdir(parents=True, exist_ok=True)
        (dest / "comparison.md").write_text(format_result(res, markdown=True, all_rows=True) + "\n")
        if res.run_dir is None or not (res.run_dir / "run.mcap").is_file():
            res.artifacts.append("no run.mcap to keep")
            return
        for f in ("run.mcap", "kpis.json"):
            if (res.run_dir / f).is_file():
                shutil.copy2(res.run_dir / f, dest / f)
        res.artifacts.append(str(dest / "run.mcap"))
    except OSError as exc:
        res.artifacts.append(f"could not keep artifacts: {exc}")
        return
    if not video:
        return
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ)
    env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MUJOCO_GL", "egl")
    code = ("import sys; from testbed.viz.render import render_run; "
            "render_run(sys.argv[1], sys.argv[2], camera='overview', size=(640, 360), fps=15, speed=8.0)")
    try:
        p = subprocess.run([sys.executable, "-c", code, str(dest / "run.mcap"), str(dest / "video.mp4")],
                           capture_output=True, text=True, timeout=timeout, env=env)
        if p.returncode == 0 and (dest / "video.mp4").is_file():
            res.artifacts.append(str(dest / "video.mp4"))
        else:
            tail = (p.stderr or p.stdout).strip().splitlines()[-1:] or [f"exit code {p.returncode}"]
            res.artifacts.append(f"render failed: {tail[0]}")
    except (OSError, subprocess.TimeoutExpired) as exc:
        res.artifacts.append(f"render failed: {exc}")


def write_summary(report: RegressionReport, path: Path) -> None:
    lines = [f"# Regression {'update' if report.update else 'check'}: "
             f"{'FAILED' if report.exit_code else 'passed'}", "",
             f"{len(report.results)} scenario(s), {len(report.failed)} failing; wall time "
             f"{report.wall_time_s:.1f} s, CPU {sum(r.cpu_time_s for r in report.results):.1f} s "
             f"(timing figures are advisory and never fail the check).", ""]
    lines.append(_table(
        ["scenario", "verdict", "identical", "failed metrics", "max pos. dev. m", "wall s", "CPU s",
         "baseline wall s"],
        [[r.name, r.verdict, {True: "yes", False: "no", None: "-"}[r.identical],
          ", ".join(x.metric for x in r.rows if x.failed) or "-",
          _fmt(max((t.max_dev_m for t in r.trace_rows if t.max_dev_m is not None), default=None)),
          f"{r.wall_time_s:.1f}", f"{r.cpu_time_s:.1f}", _fmt(r.baseline_info.get("wall_time_s"))]
         for r in report.results], True))
    if report.stale_baselines:
        lines += ["", "Baselines without a set entry (not compared): " + ", ".join(report.stale_baselines)]
    for r in report.results:
        lines += ["", format_result(r, markdown=True)]
        if r.artifacts:
            lines += ["", "Artifacts: " + "; ".join(r.artifacts)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def regress(update: bool = False, only=None, out_dir: Path = Path("out/regress"),
            artifacts_dir: Path | None = None, *, set_file: Path | None = None,
            baseline_dir: Path | None = None, echo: Callable[[str], None] = print,
            render: bool = True, progress: Callable[[int, int, str], None] | None = None) -> RegressionReport:
    """Run the regression set and compare (or, with ``update``, rewrite the baselines and
    print the diff against the old ones). ``only``: entry names (list or "A,B").
    ``progress(done, total, label)`` is called after each entry.
    Raises RegressionError for a bad set file or unknown names."""
    out_dir = Path(out_dir)
    baseline_dir = Path(baseline_dir or default_baseline_dir())
    entries = load_set(set_file)
    selected = _select(entries, only)
    versions = current_versions()
    results: list[ScenarioResult] = []
    t_all = time.perf_counter()
    for e in selected:
        run_dir = out_dir / e.name
        if run_dir.exists():
            shutil.rmtree(run_dir)
        bpath = baseline_dir / f"{e.name}.json"
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            rr = run_entry(e, run_dir)
            cand = make_baseline(e, rr.kpis, rr.traces, versions=versions)
        except Exception as exc:   # a crash of one scenario must not hide the others
            res = ScenarioResult(e.name, e.scenario, "error", messages=[f"run failed: {type(exc).__name__}: {exc}"],
                                 wall_time_s=time.perf_counter() - t0, run_dir=run_dir)
            results.append(res)
            echo(format_result(res))
            if progress is not None:
                progress(len(results), len(selected), f"{e.name}: {res.verdict}")
            continue
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if rr.status == "interrupted":     # Ctrl-C / SIGTERM: no baseline or verdict from a partial run
            echo(f"{e.name}: interrupted; stopping (nothing compared or written for it)")
            raise KeyboardInterrupt
        old = None
        old_error = None
        if bpath.is_file():
            try:
                old = read_baseline(bpath)
            except (RegressionError, ValueError, OSError) as exc:
                old_error = str(exc)
        if update:
            if old is not None:
                res = compare(old, cand, check_version=False)
                res.messages.insert(0, f"baseline rewritten; diff against the old one (made with "
                                       f"{_version_text(old.get('versions', {}))}):")
                res.verdict = "updated"
            else:
                res = ScenarioResult(e.name, e.scenario, "new", messages=[f"new baseline {bpath}"]
                                     + ([old_error] if old_error else []), info=cand["info"])
            res.messages += cand["notes"]
            write_baseline(bpath, cand)
        elif old is None:
            res = ScenarioResult(e.name, e.scenario, "missing_baseline", info=cand["info"],
                                 messages=[old_error or f"no baseline {bpath}; {REGENERATE_HINT}"])
        else:
            res = compare(old, cand, versions=versions)
        if rr.status != "ok":
            res.messages.append(f"run status: {rr.status}")
        res.wall_time_s, res.cpu_time_s = wall, cpu
        res.run_dir = run_dir
        results.append(res)
        echo(format_result(res) + f"\n  ({wall:.1f} s wall, {cpu:.1f} s CPU)")
        if progress is not None:
            progress(len(results), len(selected), f"{e.name}: {res.verdict}")
    stale = []
    if not only and baseline_dir.is_dir():
        names = {e.name for e in entries}
        stale = sorted(p.stem for p in baseline_dir.glob("*.json") if p.stem not in names)
    report = RegressionReport(results, update, time.perf_counter() - t_all, out_dir / "summary.md", stale)
    write_summary(report, report.summary_path)     # before any rendering
    if artifacts_dir is not None and not update:
        for r in report.failed:
            render_artifacts(r, Path(artifacts_dir), video=render)
        if report.failed:
            write_summary(report, report.summary_path)
    echo("")
    echo(_table(["scenario", "verdict", "wall s", "CPU s"],
                [[r.name, r.verdict + (" (identical)" if r.identical else ""), f"{r.wall_time_s:.1f}",
                  f"{r.cpu_time_s:.1f}"] for r in results], False))
    if stale:
        echo(f"baselines without a set entry (not compared): {', '.join(stale)}")
    echo(f"regression {'update' if update else 'check'}: {len(report.failed)} of {len(results)} failing, "
         f"{report.wall_time_s:.1f} s; wrote {report.summary_path}")
    return report


def _version_text(v: dict) -> str:
    return ", ".join(f"{p} {v.get(p, '?')}" for p in STRICT_VERSION_PACKAGES)
