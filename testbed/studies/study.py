"""Model-mismatch sensitivity studies: a YAML study file, validated strictly, planned into runs.

A study names base scenarios (registry names or paths, relative to the study file) and,
optionally, controllers applied to every vessel; each (scenario, controller) pair is a
*case*. Parameters are perturbed through ``--set``-style dotted keys (``target``), where
``vessels.all.`` (or ``vessels.followers.`` / ``vessels.leader.``) expands to every matching
vessel, and a list of targets moves together (one factor, e.g. m11, m22 and m33 scaled as one
"mass"). Ranges are relative (``scale``: factors on the nominal value, read from the
vessel's params.yaml, the scenario, the field preset or the component's defaults) or
absolute (``values`` or ``range``). Designs: ``oat`` (one at a time, plus the nominal run),
``grid`` (full factorial), ``lhs`` (Latin hypercube) and ``mc`` (Monte Carlo), both with
``samples`` and a ``seed``; every design point is repeated for each of ``seeds`` (the
scenario's ``seed``, i.e. the noise of wind, sensors and channel).

Metrics are KPI paths of kpis.json (``vessels.*.control_rmse``, ``min_separation``,
``solver.*.failures``...) aggregated over the ``*`` matches by mean/max/min/sum; thresholds
are ``"<metric or KPI path> <op> <number or KPI path>"`` (``min_separation >= d_safe``).

:func:`load_study` refuses a bad file (unknown key, unknown parameter, empty range, zero
samples...) naming the file and the field; :func:`plan` expands it into runs and validates
every run's overrides with :func:`testbed.scenario.schema.load` before anything is run.

Example (scenarios/studies/tiny.yaml)::

    name: tiny
    scenarios: [S4]
    overrides: [timing.duration=8, timing.kpi_warmup=2]
    parameters:
      - {name: m11, target: vessels.all.plant_params.m11, scale: [0.8, 1.2]}
    design: {kind: oat}
    metrics:
      - {name: control_rmse, path: vessels.*.control_rmse, agg: mean}
    thresholds: ["min_separation >= d_safe", "vessel_contacts == 0"]
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import operator
import re
from pathlib import Path
from typing import Any, Literal, Optional, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from testbed.errors import TestbedError, parse_yaml, read_text


class StudyError(TestbedError):
    """Bad study input: the message names the study file and the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ---------------------------------------------------------------------------------- schema

class CaseSpec(_Strict):
    name: str = Field(pattern=r"^[A-Za-z0-9_.+-]+$", description="Label of this controller case")
    controller: Optional[str] = Field(None, description="Controller registry name set on every vessel "
                                                        "(pi, nmpc, flmpc); none = the scenario's")
    overrides: list[str] = Field(default_factory=list, description="Extra dotted.key=value overrides of this case")


class ParameterSpec(_Strict):
    name: str = Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$", description="Parameter label (report, Parquet column p.<name>)")
    target: Union[str, list[str]] = Field(
        description="Dotted key(s) as for --set; 'vessels.all.' / 'vessels.followers.' / 'vessels.leader.' expand "
                    "to the matching vessels; several targets move together (one factor)")
    scale: Optional[list[float]] = Field(None, description="Relative: factors on the nominal value, -. oat/grid: "
                                                           "the levels; lhs/mc: [lo, hi], uniform")
    values: Optional[list[float]] = Field(None, description="Absolute values in the target's unit. oat/grid: the "
                                                            "levels; lhs/mc: drawn uniformly from the list")
    range: Optional[tuple[float, float]] = Field(None, description="Absolute [lo, hi] in the target's unit. lhs/mc: "
                                                                  "uniform; oat/grid: 'points' evenly spaced levels")
    points: Optional[int] = Field(None, ge=2, description="oat/grid with 'range': number of levels, -")

    @field_validator("target")
    @classmethod
    def _targets(cls, v):
        lst = [v] if isinstance(v, str) else list(v)
        if not lst:
            raise ValueError("needs at least one target")
        for t in lst:
            if not re.fullmatch(r"[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)+|[A-Za-z0-9_]+", t):
                raise ValueError(f"'{t}' is not a dotted key")
            if t.split(".")[0] in ("seed", "name"):
                raise ValueError(f"'{t}': use 'seeds' to replicate; '{t}' cannot be a parameter")
        return v

    @model_validator(mode="after")
    def _one_range(self):
        given = [k for k in ("scale", "values", "range") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of 'scale', 'values' or 'range' (got {given or 'none'})")
        for k in ("scale", "values"):
            lst = getattr(self, k)
            if lst is not None:
                if not lst:
                    raise ValueError(f"'{k}' is empty")
                if not all(math.isfinite(x) for x in lst):
                    raise ValueError(f"'{k}' must be finite numbers")
        if self.scale is not None and any(x <= 0 for x in self.scale):
            raise ValueError("'scale' factors must be > 0")
        if self.range is not None:
            lo, hi = self.range
            if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
                raise ValueError(f"'range' [{lo}, {hi}] is empty: needs lo < hi")
        if self.points is not None and self.range is None:
            raise ValueError("'points' goes with 'range'")
        return self

    @property
    def targets(self) -> list[str]:
        return [self.target] if isinstance(self.target, str) else list(self.target)

    @property
    def relative(self) -> bool:
        return self.scale is not None


class DesignSpec(_Strict):
    kind: Literal["oat", "grid", "lhs", "mc", "cases"] = Field(
        description="oat: one at a time (+ nominal); grid: full factorial; lhs: Latin hypercube; mc: Monte "
                    "Carlo; cases: every controller case on every scenario and seed, nothing perturbed "
                    "(no parameters; used by testbed tune and testbed reproduce)")
    samples: Optional[int] = Field(None, ge=1, description="lhs/mc: number of samples, -")
    seed: int = Field(0, ge=0, description="lhs/mc: seed of the sampling (not of the runs), -")
    include_nominal: bool = Field(True, description="oat: also run the nominal point (the tornado's centre)")

    @model_validator(mode="after")
    def _samples(self):
        if self.kind in ("lhs", "mc") and self.samples is None:
            raise ValueError(f"design '{self.kind}' needs 'samples' >= 1")
        if self.kind in ("oat", "grid", "cases") and self.samples is not None:
            raise ValueError(f"'samples' is for lhs/mc, not '{self.kind}'")
        return self


class MetricSpec(_Strict):
    name: str = Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$", description="Metric name (report, Parquet column m.<name>)")
    path: str = Field(description="KPI path in kpis.json, '*' matches any vessel / solver component "
                                  "(vessels.*.control_rmse, min_separation, solver.milp.p99_ms)")
    agg: Literal["mean", "max", "min", "sum"] = Field("mean", description="Aggregation over the '*' matches")


_OPS = {">=": operator.ge, "<=": operator.le, ">": operator.gt, "<": operator.lt, "==": operator.eq,
        "!=": operator.ne}
_THRESH = re.compile(r"^\s*([A-Za-z0-9_.*]+)\s*(>=|<=|==|!=|>|<)\s*(\S+)\s*$")


class AbortWorkerSpec(_Strict):
    """For tests only: a run that makes its own worker process die, to exercise the sweep's
    crash handling (a run is recorded 'crashed', the sweep goes on with a fresh worker)."""

    run: str = Field(description="Run label or run-id prefix")
    how: Literal["kill", "segv", "exit", "hang"] = Field(
        "kill", description="kill: SIGKILL (as the OOM killer); segv: SIGSEGV (as a crash in a native library, "
                            "no core file); exit: os._exit(70); hang: block SIGINT/SIGTERM/SIGHUP and sleep (as a run "
                            "stuck in native code: only SIGKILL ends it)")
    at: float = Field(1.0, ge=0, description="Simulated time at which the worker dies, s")


class StudySpec(_Strict):
    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$", description="Study name")
    description: str = Field("", description="What the study asks")
    scenarios: list[str] = Field(min_length=1, description="Base scenarios: registry names or YAML paths "
                                                           "(relative to the study file)")
    controllers: Optional[list[Union[str, CaseSpec]]] = Field(
        None, description="Controller cases: a name (set on every vessel) or {name, controller, overrides}; "
                          "none = each scenario's own controllers")
    overrides: list[str] = Field(default_factory=list, description="dotted.key=value overrides of every run "
                                                                   "(e.g. timing.duration=120)")
    parameters: list[ParameterSpec] = Field(default_factory=list, description="Parameters to perturb (at least "
                                                                            "one; none with design 'cases')")
    design: DesignSpec = Field(description="Experimental design")
    seeds: Optional[list[int]] = Field(None, min_length=1, description="Scenario seeds: every design point is run "
                                                                       "once per seed; none = the scenario's seed")
    metrics: list[MetricSpec] = Field(default_factory=list, description="Metrics collected per run")
    thresholds: list[str] = Field(default_factory=list, description="Pass/fail: '<metric|KPI path> <op> "
                                                                    "<number|KPI path>', op in >= <= > < == !=")
    keep_mcap: list[str] = Field(default_factory=list, description="Runs whose run.mcap is kept although they "
                                                                   "pass: run labels or run-id prefixes")
    mcap: Literal["failing", "all", "none"] = Field("failing", description="Which runs keep run.mcap (plus keep_mcap)")
    abort_worker: list[AbortWorkerSpec] = Field(
        default_factory=list, description="FOR TESTS ONLY: runs that kill their own worker process (the sweep "
                                          "records them 'crashed' and goes on); never in a real study")

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if v is not None:
            if any(s < 0 for s in v):
                raise ValueError("seeds must be >= 0")
            if len(set(v)) != len(v):
                raise ValueError("seeds must be unique")
        return v

    @field_validator("thresholds")
    @classmethod
    def _thresholds(cls, v):
        for i, t in enumerate(v):
            if not _THRESH.match(t):
                raise ValueError(f"thresholds.{i} {t!r}: expected '<metric> <op> <value>', op in "
                                 f"{' '.join(_OPS)}")
        return v

    @model_validator(mode="after")
    def _names(self):
        if self.design.kind == "cases" and self.parameters:
            raise ValueError("design 'cases' perturbs nothing: give no 'parameters' (or another design)")
        if self.design.kind != "cases" and not self.parameters:
            raise ValueError(f"parameters: design '{self.design.kind}' needs at least one parameter")
        pn = [p.name for p in self.parameters]
        if len(set(pn)) != len(pn):
            raise ValueError(f"parameter names must be unique: {pn}")
        mn = [m.name for m in self.metrics]
        if len(set(mn)) != len(mn):
            raise ValueError(f"metric names must be unique: {mn}")
        if self.design.kind in ("lhs", "mc"):
            for i, p in enumerate(self.parameters):
                if p.scale is not None and len(p.scale) != 2:
                    raise ValueError(f"parameters.{i}.scale: design '{self.design.kind}' needs [lo, hi]")
                if p.scale is not None and not p.scale[0] < p.scale[1]:
                    raise ValueError(f"parameters.{i}.scale: [lo, hi] is empty: needs lo < hi")
                if p.points is not None:
                    raise ValueError(f"parameters.{i}.points: only for oat/grid")
        else:
            for i, p in enumerate(self.parameters):
                if p.range is not None and p.points is None:
                    raise ValueError(f"parameters.{i}.points: design '{self.design.kind}' with 'range' needs "
                                     "'points' (number of levels)")
        cn = [c if isinstance(c, str) else c.name for c in (self.controllers or [])]
        if len(set(cn)) != len(cn):
            raise ValueError(f"controller case names must be unique: {cn}")
        return self

    def cases(self) -> list[CaseSpec]:
        if not self.controllers:
            return [CaseSpec(name="own")]
        return [CaseSpec(name=c, controller=c) if isinstance(c, str) else c for c in self.controllers]


# ----------------------------------------------------------------------------------- KPIs

KPI_TOP = ("status", "sim_time_s", "wall_time_s", "real_time_factor", "d_safe", "min_separation",
           "min_clearance", "vessel_contacts", "wall_contacts", "obstacle_contacts", "missed_deadlines", "seed")
SOLVER_STATS = ("median_ms", "p99_ms", "max_ms", "calls", "failures", "fallbacks")


def check_kpi_path(path: str, vessel_names: set[str]) -> None:
    from testbed.sim.kpis import KPI_NAMES

    parts = path.split(".")
    if parts[0] in KPI_TOP and len(parts) == 1 and parts[0] != "status":
        return
    if parts[0] == "vessels" and len(parts) == 3:
        if parts[1] != "*" and parts[1] not in vessel_names:
            raise ValueError(f"'{path}': unknown vessel '{parts[1]}'; vessels: {sorted(vessel_names)} or *")
        if parts[2] not in KPI_NAMES:
            raise ValueError(f"'{path}': unknown vessel KPI '{parts[2]}'; allowed: {', '.join(KPI_NAMES)}")
        return
    if parts[0] == "solver" and len(parts) == 3:
        if parts[2] not in SOLVER_STATS:
            raise ValueError(f"'{path}': unknown solver statistic '{parts[2]}'; allowed: {', '.join(SOLVER_STATS)}")
        return
    raise ValueError(f"'{path}': not a KPI path; allowed: {', '.join(k for k in KPI_TOP if k != 'status')}, "
                     f"vessels.<name|*>.<{'|'.join(KPI_NAMES)}>, solver.<component|*>.<{'|'.join(SOLVER_STATS)}>")


def kpi_values(kpis: dict, path: str) -> list:
    """Values at a KPI path, '*' expanding over mapping keys (missing -> [])."""
    nodes = [kpis]
    for part in path.split("."):
        nxt = []
        for n in nodes:
            if not isinstance(n, dict):
                continue
            if part == "*":
                nxt.extend(n[k] for k in sorted(n))
            elif part in n:
                nxt.append(n[part])
        nodes = nxt
    return nodes


def _num(x) -> float:
    if x is None:
        return math.nan
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def metric_value(kpis: dict, path: str, agg: str = "mean") -> float:
    vals = [_num(v) for v in kpi_values(kpis, path)]
    if not vals:
        return math.nan
    if any(math.isnan(v) for v in vals):
        return math.nan
    return {"mean": lambda a: sum(a) / len(a), "max": max, "min": min, "sum": sum}[agg](vals)


def evaluate(study: dict, kpis: dict, status: str) -> tuple[dict, list[dict], bool]:
    """(metrics, threshold results, passed) of one run. ``study`` is ``StudySpec.model_dump()``
    (plain data, so the function runs in a worker without the study file). A NaN/None value fails
    its threshold; a run whose status is not "ok" fails."""
    metrics = {m["name"]: metric_value(kpis, m["path"], m["agg"]) for m in study["metrics"]}
    results = []
    for t in study["thresholds"]:
        lhs_s, op, rhs_s = _THRESH.match(t).groups()
        lhs = metrics[lhs_s] if lhs_s in metrics else metric_value(kpis, lhs_s, "mean")
        try:
            rhs = float(rhs_s)
        except ValueError:
            rhs = metrics[rhs_s] if rhs_s in metrics else metric_value(kpis, rhs_s, "mean")
        ok = not (math.isnan(lhs) or math.isnan(rhs)) and bool(_OPS[op](lhs, rhs))
        results.append({"threshold": t, "value": lhs, "limit": rhs, "passed": ok})
    passed = status == "ok" and all(r["passed"] for r in results)
    return metrics, results, passed


# ------------------------------------------------------------------------------- loading

def load_study(path: str | Path) -> tuple[StudySpec, str]:
    """(validated study, file text). Raises StudyError naming the file and the field."""
    path = Path(path)
    text = read_text(path, StudyError, "a study YAML")
    data = parse_yaml(text, path, StudyError)
    if not isinstance(data, dict):
        raise StudyError(f"{path}: expected a mapping at the top level (a study YAML), "
                         f"got {type(data).__name__ if data is not None else 'an empty file'}")
    try:
        st = StudySpec.model_validate(data)
    except ValidationError as exc:
        from testbed.scenario.schema import describe_validation_error

        raise StudyError(f"{path}: {describe_validation_error(exc, 'top level')}") from None
    return st, text


# ------------------------------------------------------------------------------ planning

@dataclasses.dataclass
class PlannedRun:
    run_id: str                  # hash of (scenario YAML after overrides, seed, code version)
    label: str                   # human-readable and stable: <scenario>/<case>/<point>/s<seed>
    scenario: str
    case: str
    point: int                   # design point index (0 = nominal in oat)
    point_label: str             # "nominal", "m11=0.8", "#17"...
    seed: int
    levels: dict                 # parameter -> level (factor for scale, value otherwise)
    values: dict                 # expanded target -> value set
    overrides: list              # every override, in order
    yaml_text: str               # the merged, overridden scenario (what the worker runs)
    source: str = ""             # the base scenario as given to testbed run (registry name or path)

    def command(self) -> str:
        """The ``testbed run`` command line that runs exactly this run."""
        import shlex

        return " ".join(["testbed", "run", shlex.quote(self.source or self.scenario)]
                        + [f"--set {shlex.quote(o)}" for o in self.overrides])


@dataclasses.dataclass
class Plan:
    study: StudySpec
    study_path: Path
    study_text: str
    code_version: str
    runs: list[PlannedRun]
    nominal: dict                # (scenario, case) -> {target: nominal value}


def _resolve_scenario(name: str, study_path: Path) -> str:
    p = Path(name)
    if p.suffix in (".yaml", ".yml") and not p.is_absolute():
        cand = study_path.parent / p
        if cand.is_file():
            return str(cand)
    return name


def _expand_target(target: str, sc) -> list[str]:
    parts = target.split(".")
    if parts[0] == "vessels" and len(parts) >= 3 and parts[1] in ("all", "followers", "leader"):
        sel = parts[1]
        names = [v.name for v in sc.vessels
                 if sel == "all" or (sel == "followers" and v.role == "follower") or
                 (sel == "leader" and v.role == "leader")]
        return [".".join(["vessels", n, *parts[2:]]) for n in names]
    return [target]


def _expand_overrides(overrides: list[str], sc) -> list[str]:
    out = []
    for ov in overrides:
        key, eq, val = ov.partition("=")
        out += [f"{k}={val}" for k in _expand_target(key.strip(), sc)] if eq else [ov]
    return out


_COMPONENT_CLASSES = {
    "thrusters": ("testbed.plant.thrusters", "ThrusterSettings"),
    "comm": ("testbed.world.comm_faults", "LinkSettings"),
    "wind": ("testbed.world.disturbances", "WindSettings"),
    "waves": ("testbed.world.disturbances", "WaveSettings"),
    "bank": ("testbed.world.disturbances", "BankSettings"),
}


def nominal_value(sc, target: str) -> Any:
    """The value a dotted key has in a validated scenario, including what the plant uses when the
    scenario leaves it out: vessel parameters from the model's params.yaml, plant components from
    the field preset or the component's defaults. Raises ValueError for an unknown key."""
    import importlib

    from testbed.world.environment import resolve_plant_spec
    from testbed.plant.vessel_model import VesselParams

    parts = target.split(".")
    if parts[0] == "vessels" and len(parts) == 4 and parts[2] in ("plant_params", "design_params"):
        v = next((x for i, x in enumerate(sc.vessels) if x.name == parts[1] or str(i) == parts[1]), None)
        if v is None:
            raise ValueError(f"unknown vessel '{parts[1]}'")
        from testbed.scenario.schema import _PARAM_FIELDS

        if parts[3] not in _PARAM_FIELDS:
            raise ValueError(f"unknown parameter '{parts[3]}'; allowed: {', '.join(_PARAM_FIELDS)}")
        if parts[2] == "design_params" and v.design_model is not None and parts[3] in ("m11", "m22", "m33", "Xu",
                                                                                      "Yv", "Nr", "a", "b"):
            from testbed.scenario.schema import design_fossen_params

            return getattr(design_fossen_params(v), parts[3])
        p = VesselParams.load(v.model).replace(**getattr(v, parts[2]))
        return getattr(p, parts[3])
    if parts[0] == "plant" and len(parts) >= 3 and parts[1] in ("thrusters", "comm", "wind", "waves", "bank",
                                                                "current"):
        eff = resolve_plant_spec(sc.plant).get(parts[1]) or {}
        if len(parts) == 3 and parts[2] in eff:
            return eff[parts[2]]
        if parts[1] == "current":
            from testbed.world.disturbances import CanalCurrentSettings, UniformCurrent

            cls = CanalCurrentSettings if eff.get("kind") == "canal" else UniformCurrent
        else:
            mod, name = _COMPONENT_CLASSES[parts[1]]
            cls = getattr(importlib.import_module(mod), name)
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if len(parts) != 3 or parts[2] not in fields:
            raise ValueError(f"unknown field '{'.'.join(parts[2:])}' of plant.{parts[1]}; allowed: {sorted(fields)}")
        f = fields[parts[2]]
        if f.default is not dataclasses.MISSING:
            return f.default
        raise ValueError(f"plant.{parts[1]}.{parts[2]} has no default; give absolute 'values' or 'range'")
    node: Any = sc
    for part in parts:
        if isinstance(node, (list, tuple)):
            match = [x for i, x in enumerate(node) if str(i) == part or getattr(x, "name", None) == part]
            if not match:
                raise ValueError(f"'{part}' is not an index or name")
            node = match[0]
        elif isinstance(node, BaseModel):
            if part not in type(node).model_fields:
                raise ValueError(f"unknown field '{part}'")
            node = getattr(node, part)
        elif isinstance(node, dict):
            if part not in node:
                raise ValueError(f"'{part}' is not set in the scenario; give absolute 'values' or 'range'")
            node = node[part]
        else:
            raise ValueError(f"'{part}': not a mapping")
    return node


def _levels(p: ParameterSpec) -> list[float]:
    if p.scale is not None:
        return list(p.scale)
    if p.values is not None:
        return list(p.values)
    lo, hi = p.range
    return [lo + (hi - lo) * i / (p.points - 1) for i in range(p.points)]


def _samples(study: StudySpec) -> list[dict[str, float]]:
    import numpy as np

    d = study.design
    params = study.parameters
    rng = np.random.default_rng(d.seed)
    n, k = d.samples, len(params)
    if d.kind == "lhs":
        u = (rng.permuted(np.tile(np.arange(n), (k, 1)), axis=1).T + rng.random((n, k))) / n
    else:
        u = rng.random((n, k))
    out = []
    for row in u:
        pt = {}
        for p, x in zip(params, row):
            if p.values is not None:
                pt[p.name] = float(p.values[min(int(x * len(p.values)), len(p.values) - 1)])
            else:
                lo, hi = p.scale if p.scale is not None else p.range
                pt[p.name] = float(lo + (hi - lo) * x)
        out.append(pt)
    return out


def design_points(study: StudySpec) -> list[tuple[str, dict[str, float | None]]]:
    """(point label, parameter -> level or None for nominal), in a fixed order."""
    params = study.parameters
    kind = study.design.kind
    if kind == "cases":
        return [("nominal", {})]
    if kind == "oat":
        pts = [("nominal", {p.name: None for p in params})] if study.design.include_nominal else []
        for p in params:
            for lv in _levels(p):
                if p.relative and lv == 1.0:
                    continue
                pts.append((f"{p.name}={lv:g}", {q.name: (lv if q is p else None) for q in params}))
        return pts
    if kind == "grid":
        pts = []
        for combo in itertools.product(*[_levels(p) for p in params]):
            pts.append((",".join(f"{p.name}={lv:g}" for p, lv in zip(params, combo)),
                        {p.name: lv for p, lv in zip(params, combo)}))
        return pts
    return [(f"#{i}", pt) for i, pt in enumerate(_samples(study))]


def _fmt(x: float) -> str:
    return repr(float(x))


def plan(study_path: str | Path, code_version: str | None = None) -> Plan:
    """Expand a study into runs; every run's overrides are validated with scenario.load (a
    StudyError names the study file, the field and the scenario's complaint) before returning."""
    from testbed.scenario.schema import ScenarioError, load

    study_path = Path(study_path)
    st, text = load_study(study_path)
    cv = code_version or code_version_string()
    pts = design_points(st)
    runs: list[PlannedRun] = []
    nominal: dict = {}
    for si, scen in enumerate(st.scenarios):
        sname = _resolve_scenario(scen, study_path)
        for ci, case in enumerate(st.cases()):
            where = f"controllers.{ci}" if st.controllers else f"scenarios.{si}"
            try:
                sc0, _ = load(sname, [])
                base_ov = _expand_overrides(st.overrides, sc0)
                sc0, _ = load(sname, base_ov)
            except ScenarioError as exc:
                raise StudyError(f"{study_path}: scenarios.{si} / overrides: {exc}") from None
            case_ov = []
            if case.controller is not None:
                case_ov += [f"vessels.{v.name}.controller.name={case.controller}" for v in sc0.vessels]
            case_ov += _expand_overrides(case.overrides, sc0)
            try:
                sc_nom, _ = load(sname, base_ov + case_ov)
            except ScenarioError as exc:
                raise StudyError(f"{study_path}: {where}: {exc}") from None
            vnames = {v.name for v in sc_nom.vessels}
            for mi, m in enumerate(st.metrics):
                try:
                    check_kpi_path(m.path, vnames)
                except ValueError as exc:
                    raise StudyError(f"{study_path}: metrics.{mi}.path: {exc}") from None
            mnames = {m.name for m in st.metrics}
            for ti, t in enumerate(st.thresholds):
                lhs, _, rhs = _THRESH.match(t).groups()
                for side in (lhs, rhs):
                    if side in mnames:
                        continue
                    try:
                        float(side)
                        if side is lhs:
                            raise ValueError(f"'{side}': the left side must be a metric or KPI path")
                        continue
                    except ValueError as exc:
                        if "left side" in str(exc):
                            raise StudyError(f"{study_path}: thresholds.{ti}: {exc}") from None
                    try:
                        check_kpi_path(side, vnames)
                        if "*" in side:
                            raise ValueError(f"'{side}': a path with '*' needs a metric (with 'agg')")
                    except ValueError as exc:
                        raise StudyError(f"{study_path}: thresholds.{ti}: {exc} (metrics: "
                                         f"{', '.join(sorted(mnames)) or 'none'})") from None
            label_scen = sc_nom.name if not Path(sname).suffix else Path(sname).stem
            case_label = case.name if st.controllers else "+".join(
                dict.fromkeys(v.controller.name for v in sc_nom.vessels))
            # expanded targets and nominal values
            expanded: dict[str, list[tuple[str, Any]]] = {}
            for pi, p in enumerate(st.parameters):
                lst = []
                for ti, t in enumerate(p.targets):
                    tfield = f"parameters.{pi}.target" + (f".{ti}" if not isinstance(p.target, str) else "")
                    for et in _expand_target(t, sc_nom):
                        try:
                            nv = nominal_value(sc_nom, et)
                        except ValueError as exc:
                            if p.relative:
                                raise StudyError(f"{study_path}: {tfield}: '{et}': {exc}") from None
                            nv = None
                        if p.relative:
                            if not isinstance(nv, (int, float)) or isinstance(nv, bool):
                                raise StudyError(f"{study_path}: {tfield}: '{et}' has nominal value {nv!r}, "
                                                 "not a number; 'scale' needs one")
                            if nv == 0:
                                raise StudyError(f"{study_path}: parameters.{pi}.scale: nominal value of '{et}' "
                                                 "is 0; give absolute 'values' or 'range'")
                        lst.append((et, nv))
                expanded[p.name] = lst
            nominal[(label_scen, case_label)] = {et: nv for lst in expanded.values() for et, nv in lst}
            seeds = st.seeds if st.seeds is not None else [sc_nom.seed]
            for pidx, (plabel, levels) in enumerate(pts):
                vals: dict[str, float] = {}
                for p in st.parameters:
                    lv = levels[p.name]
                    if lv is None:
                        continue
                    for et, nv in expanded[p.name]:
                        vals[et] = nv * lv if p.relative else lv
                pov = [f"{k}={_fmt(v)}" for k, v in vals.items()]
                for seed in seeds:
                    ov = base_ov + case_ov + pov + [f"seed={seed}"]
                    run = PlannedRun("", f"{label_scen}/{case_label}/{plabel}/s{seed}", label_scen, case_label,
                                     pidx, plabel, seed, dict(levels), vals, ov, "")
                    runs.append((run, sname, where))
    # validate every run's overrides like a scenario file, then hash
    names = [p.name for p in st.parameters]
    out = []
    for run, sname, where in runs:
        try:
            _, rtext = load(sname, run.overrides)
        except ScenarioError as exc:
            changed = [f"parameters.{names.index(n)}" for n, lv in run.levels.items() if lv is not None]
            raise StudyError(f"{study_path}: {', '.join(changed) or where} (run {run.label}): {exc}") from None
        run.yaml_text = rtext
        run.source = sname
        run.run_id = run_hash(rtext, run.seed, cv + outside_code_hash(rtext))
        out.append(run)
    for i, k in enumerate(st.keep_mcap):
        if not any(r.label == k or r.run_id.startswith(k) for r in out):
            raise StudyError(f"{study_path}: keep_mcap.{i}: '{k}' is no planned run's label or id prefix")
    for i, a in enumerate(st.abort_worker):
        if not any(r.label == a.run or r.run_id.startswith(a.run) for r in out):
            raise StudyError(f"{study_path}: abort_worker.{i}.run: '{a.run}' is no planned run's label or id prefix")
    return Plan(st, study_path, text, cv, out, nominal)


def outside_code_hash(yaml_text: str) -> str:
    """'' for a scenario with only package controllers; else '+ext.<hash>' of the outside
    controller code it names (file contents, or the module's file), so that editing a
    user's controller changes the run ids of the runs that sail it."""
    import importlib.util

    import yaml

    from controllers import registry as creg

    data = yaml.safe_load(yaml_text) or {}
    parts = []
    for v in data.get("vessels") or []:
        c = (v or {}).get("controller") or {}
        spec = f"{c['file']}:{c.get('class')}" if c.get("file") else str(c.get("name", ""))
        if not creg.is_outside_code(spec):
            continue
        target, _ = creg.split_spec(spec)
        path = Path(target) if c.get("file") else None
        if path is None:
            try:
                found = importlib.util.find_spec(target.split(":")[0])
                path = Path(found.origin) if found is not None and found.origin else None
            except (ImportError, ValueError):
                path = None
        body = path.read_bytes() if path is not None and path.is_file() else b"?"
        parts.append(spec.encode() + b"\0" + body)
    if not parts:
        return ""
    return "+ext." + hashlib.sha256(b"\0".join(sorted(set(parts)))).hexdigest()[:12]


def run_hash(yaml_text: str, seed: int, code_version: str) -> str:
    h = hashlib.sha256()
    h.update(yaml_text.encode())
    h.update(b"\0seed=" + str(seed).encode())
    h.update(b"\0code=" + code_version.encode())
    return h.hexdigest()[:20]


# --------------------------------------------------------------------------- code version

# The subpackages whose code determines a run's result (the layout keeps analysis, CLI,
# logs, rendering, studies and reports in other folders, so no list of exceptions is kept).
RUN_PACKAGES = ("plant", "world", "scenario", "sim")


def source_hash() -> str:
    """Hash of the source that determines a run: testbed's RUN_PACKAGES and controllers/
    (Python files), the vessel models and the maps."""
    from testbed import resources

    testbed_root = Path(__file__).resolve().parents[1]
    root = testbed_root.parent
    files = []
    for pkg in [testbed_root / d for d in RUN_PACKAGES] + [root / "controllers"]:
        if pkg.is_dir():
            files += sorted(pkg.rglob("*.py"))
    for d in (resources.models_dir(), resources.scenarios_dir() / "maps"):
        files += [p for p in sorted(d.rglob("*")) if p.is_file() and p.suffix in (".yaml", ".xml", ".py")]
    h = hashlib.sha256()
    for p in files:
        if "__pycache__" in p.parts:
            continue
        try:
            rel = p.relative_to(root)
        except ValueError:
            rel = p.name
        h.update(str(rel).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:12]


def code_version_string() -> str:
    """'<git commit>+src.<source hash>' in a checkout, else '<package version>+src.<source hash>'.
    The source hash makes uncommitted edits count (git is only read: rev-parse HEAD)."""
    import subprocess

    from testbed import __version__

    commit = ""
    try:
        root = Path(__file__).resolve().parents[2]
        if (root / ".git").exists():
            commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                    timeout=5).stdout.strip()
    except Exception:
        commit = ""
    return f"{commit or 'v' + __version__}+src.{source_hash()}"
