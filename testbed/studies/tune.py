"""``testbed tune CONTROLLER``: one tuning protocol for every controller, on the sweep engine.

The paper sets beta, Q_FL, A, B, the rho term, the allocation weights, the PI's structure
and gains and the NMPC's Q and R by hand and says nothing about how. So that a ranking is
not a statement about hand-set knobs, every controller is tuned by the same protocol:

* **Scenarios** (``scenarios/tuning/``, listed in ``scenarios/tuning/tune.yaml``): not
  S1-S6 or E2-E6; other routes, another map, other seeds, 150 s instead of 300 s, one on
  the ``field`` plant. The controller under tuning sails every vessel.
* **Parameters**: the controller's free parameters and its allocation's, each a range
  (absolute, or a factor on the default; linear or logarithmic) or a set of choices, per
  controller in tune.yaml. A parameter may move several settings together (``kp.*``).
* **Objective**: the paper's equally weighted KPIs (eq. 33-37), each normalised by the same
  *reference*: the hand-set PI on the same tuning scenario and seed (so scores of different
  controllers are comparable), with a floor on near-zero reference values (``floor_fraction``
  of the median of that KPI over the reference runs); the score is the arithmetic mean of
  KPI / max(reference, floor) over every (scenario, seed, vessel, KPI) whose reference is
  not 0 (a vessel without local planner has guidance RMSE 0 by construction; left out).
* **Constraints**: every run ``status == ok``, ``min_separation >= d_safe`` and no contact
  (vessel, wall, obstacle). An infeasible candidate scores 100 + 10 * violation + objective,
  violation = sum over its runs of (d_safe - min_separation)+ + contacts + 10 [status != ok],
  so it ranks after every feasible one.
* **Method**: a space-filling design refined by a derivative-free optimiser. The hand-set
  defaults are candidate 0; a scrambled Latin hypercube (scipy.stats.qmc, seeded) fills the
  first ``initial_fraction`` of the candidates; the rest come in rounds of ``batch`` from a
  (1 + lambda) evolution strategy in the unit cube of the parameters: lambda Gaussian steps
  of size sigma around the best candidate so far (clipped to the cube); sigma x1.5 after a
  round that improved the best (at most 0.5), x0.6 otherwise (at least 0.02).
* **Budget**: the same number of runs for every controller (``budget``; candidates = budget /
  (scenarios x seeds)). The reference runs (one per scenario and seed) are not counted;
  they are shared by every controller's tune.
* **Engine**: every round is a study file (design ``cases``: one case per candidate) run by
  :func:`testbed.studies.sweep.sweep` into one records database, so a tune is resumable
  (rerun the same command: finished runs are skipped, nothing is recomputed; the rounds are
  a deterministic function of the finished records and the seeds) and can use Dask.
* **Lag model** (``lag_aware``): on a plant with thruster dynamics, the allocation of a
  controller that has one (PI, FL-MPC) is given the plant's thruster time constant as its
  lag model (the designer knows the thrusters; README "E3 on the field plant"). The tuned
  file records this, and ``--tuned`` applies the same rule.

Outputs (``OUT`` = ``--out``, default ``out/tune``): ``OUT/sweep/records.sqlite`` (+ Parquet),
one records database for every controller's tune (the reference runs once);
``OUT/reference/`` (its scenarios and study); per controller ``OUT/<controller>/``:
``rounds/round_NN.yaml`` (the studies, rerunnable with ``testbed sweep``), ``scenarios/``
(the tuning scenarios with the controller on every vessel), ``tune.json`` (every
candidate), ``report.md`` and ``convergence.png``; when complete,
``TUNED_DIR/<controller>.yaml`` (default ``scenarios/tuned/``): the settings and their
provenance (budget, seeds, objective, constraints, date, code version, wall time) and every
feasible candidate's scores (``draws``, read by ``testbed reproduce``).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import time
from pathlib import Path
from typing import Any, Literal, Optional, Union

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from testbed.errors import TestbedError, load_yaml, parse_yaml, read_text


class TuneError(TestbedError):
    """Bad tune input (spec file, controller, options): the message names the file and field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class TuneParameter(_Strict):
    name: str = Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$", description="Parameter label")
    keys: Union[str, list[str]] = Field(description="Settings key(s) it sets, dotted within the controller's "
                                                    "settings: 'beta', 'kp.0', 'kp.*' (every element), "
                                                    "'allocation.wd_diag.*'")
    range: Optional[tuple[float, float]] = Field(None, description="Absolute [lo, hi] of the value")
    scale: Optional[tuple[float, float]] = Field(None, description="[lo, hi] of a factor on each key's default")
    choices: Optional[list[Any]] = Field(None, min_length=2, description="Values to choose from")
    log: bool = Field(False, description="Logarithmic (range/scale > 0)")

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in ("range", "scale", "choices") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of 'range', 'scale' or 'choices' (got {given or 'none'})")
        for k in ("range", "scale"):
            v = getattr(self, k)
            if v is not None:
                lo, hi = v
                if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                    raise ValueError(f"'{k}' [{lo}, {hi}] is empty: needs lo < hi")
                if (self.log or k == "scale") and lo <= 0:
                    raise ValueError(f"'{k}' needs lo > 0 ({'log' if self.log else 'a factor'})")
        if self.choices is not None and self.log:
            raise ValueError("'log' is for 'range' or 'scale'")
        return self

    @property
    def key_list(self) -> list[str]:
        return [self.keys] if isinstance(self.keys, str) else list(self.keys)

    def value(self, x: float):
        """The parameter's value at x in [0, 1]."""
        x = min(max(float(x), 0.0), 1.0)
        if self.choices is not None:
            return self.choices[min(int(x * len(self.choices)), len(self.choices) - 1)]
        lo, hi = self.range if self.range is not None else self.scale
        if self.log:
            return float(lo * (hi / lo) ** x)
        return float(lo + (hi - lo) * x)

    def position(self, value) -> float:
        """x in [0, 1] of a value (clipped; the inverse of ``value``)."""
        if self.choices is not None:
            i = self.choices.index(value) if value in self.choices else 0
            return (i + 0.5) / len(self.choices)
        lo, hi = self.range if self.range is not None else self.scale
        v = float(value)
        if self.log:
            x = math.log(max(v, 1e-300) / lo) / math.log(hi / lo)
        else:
            x = (v - lo) / (hi - lo)
        return min(max(x, 0.0), 1.0)


class TuneSpec(_Strict):
    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    scenarios: list[str] = Field(min_length=1, description="Tuning scenario files, relative to the spec")
    seeds: Optional[list[int]] = Field(None, min_length=1, description="Seeds per scenario; none = each "
                                                                       "scenario's own seed")
    reference: str = Field("pi", description="Controller whose hand-set defaults normalise every KPI")
    floor_fraction: float = Field(0.1, ge=0, le=1, description="Floor on a reference KPI: this fraction of "
                                                               "its median over the reference runs")
    budget: int = Field(120, ge=1, description="Runs per controller (the same for every controller)")
    initial_fraction: float = Field(0.5, gt=0, le=1, description="Share of the candidates in the "
                                                                  "space-filling design (incl. the defaults)")
    batch: int = Field(4, ge=1, description="Candidates per refinement round")
    design_seed: int = Field(0, ge=0, description="Seed of the Latin hypercube and the evolution strategy")
    sigma0: float = Field(0.2, gt=0, le=1, description="Initial step of the evolution strategy (unit cube)")
    lag_aware: bool = Field(True, description="On plants with thruster dynamics, give allocations the "
                                              "plant's thruster time constant as their lag model")
    controllers: dict[str, list[TuneParameter]] = Field(description="Parameters per controller")


# ------------------------------------------------------------------------------ settings

def default_settings(controller: str) -> dict:
    """The controller's default settings as plain data (tuples -> lists, nested dataclasses
    -> mappings)."""
    from controllers import registry

    st = registry.make_settings(controller, None)
    if not dataclasses.is_dataclass(st):
        return dict(st)
    return json.loads(json.dumps(dataclasses.asdict(st)))


def _element_keys(key: str, defaults: dict) -> list[tuple[list[str], Optional[int]]]:
    """[(path to the field, element index or None)] of one dotted key ('*' = every element)."""
    parts = key.split(".")
    idx: Any = None
    if parts[-1] == "*" or parts[-1].isdigit():
        idx = parts[-1]
        parts = parts[:-1]
    node: Any = defaults
    for p in parts:
        if not isinstance(node, dict) or p not in node:
            raise KeyError(f"'{key}': '{p}' is not a settings field")
        node = node[p]
    if idx is None:
        if isinstance(node, (list, dict)):
            raise KeyError(f"'{key}': a vector or mapping; name an element ('.0') or every element ('.*')")
        return [(parts, None)]
    if not isinstance(node, list):
        raise KeyError(f"'{key}': '{parts[-1]}' is not a vector")
    if idx == "*":
        return [(parts, i) for i in range(len(node))]
    if int(idx) >= len(node):
        raise KeyError(f"'{key}': element {idx} of a vector of {len(node)}")
    return [(parts, int(idx))]


def _get(d: dict, path: list[str]):
    for p in path:
        d = d[p]
    return d


def candidate_settings(controller: str, params: list[TuneParameter], x: np.ndarray) -> tuple[dict, dict]:
    """({parameter: value}, settings changed from the defaults as a nested mapping) at x."""
    defaults = default_settings(controller)
    full = json.loads(json.dumps(defaults))
    values = {}
    for p, xi in zip(params, x):
        v = p.value(xi)
        if isinstance(v, float):
            v = _round(v)
        values[p.name] = v
        for key in p.key_list:
            for path, idx in _element_keys(key, defaults):
                d0 = _get(defaults, path)
                base = d0 if idx is None else d0[idx]
                new = _round(base * v) if p.scale is not None else v
                parent = _get(full, path[:-1])
                if idx is None:
                    parent[path[-1]] = new
                else:
                    parent[path[-1]][idx] = new
    return values, _changed(defaults, full)


def _round(v: float) -> float:
    """Four significant digits: the settings files stay readable; far below what matters."""
    return float(f"{float(v):.4g}")


def _changed(defaults: dict, full: dict) -> dict:
    out = {}
    for k, v in full.items():
        d = defaults.get(k)
        if isinstance(v, dict) and isinstance(d, dict):
            sub = _changed(d, v)
            if sub:
                out[k] = sub
        elif v != d:
            out[k] = v
    return out


def default_position(controller: str, params: list[TuneParameter]) -> np.ndarray:
    """The hand-set defaults' place in the unit cube (clipped where a range excludes them)."""
    defaults = default_settings(controller)
    x = []
    for p in params:
        path, idx = _element_keys(p.key_list[0], defaults)[0]
        d0 = _get(defaults, path)
        v = d0 if idx is None else d0[idx]
        x.append(p.position(1.0 if p.scale is not None else v))
    return np.asarray(x, dtype=float)


def _yaml_value(v) -> str:
    """A value as --set text that YAML reads back as the same value (PyYAML reads '1e-05'
    as a string: floats always get a '.' in the mantissa)."""
    if isinstance(v, bool) or v is None:
        return json.dumps(v)
    if isinstance(v, float):
        r = repr(v)
        if "e" in r and "." not in r.split("e")[0]:
            r = r.replace("e", ".0e")
        return r
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_yaml_value(x) for x in v) + "]"
    return json.dumps(v)


def settings_overrides(vessel: str, changes: dict, prefix: str = "") -> list[str]:
    """``vessels.<vessel>.controller.settings.<key>=<value>`` for each changed field (nested
    mappings such as ``allocation`` field by field)."""
    out = []
    for k, v in changes.items():
        if isinstance(v, dict):
            out += settings_overrides(vessel, v, f"{prefix}{k}.")
        else:
            out.append(f"vessels.{vessel}.controller.settings.{prefix}{k}={_yaml_value(v)}")
    return out


def thruster_lag(sc) -> Optional[float]:
    """The plant's thruster time constant, s, when the scenario has thruster dynamics."""
    from testbed.plant.thrusters import ThrusterSettings
    from testbed.world.environment import resolve_plant_spec

    eff = resolve_plant_spec(sc.plant)
    if "thrusters" not in eff:
        return None
    th = eff["thrusters"] if isinstance(eff["thrusters"], dict) else {}
    return float(th.get("time_constant", ThrusterSettings().time_constant))


def _has_allocation(controller: str) -> bool:
    try:
        return "allocation" in default_settings(controller)
    except Exception:
        return False


def lag_overrides(sc) -> list[str]:
    """The lag model for every vessel whose controller has an allocation, on a plant with
    thruster dynamics (module docstring, "Lag model"); [] otherwise."""
    T = thruster_lag(sc)
    if T is None:
        return []
    return [f"vessels.{v.name}.controller.settings.allocation.lag_time_constant={T!r}"
            for v in sc.vessels if v.controller.name and _has_allocation(v.controller.name)]


def tuned_dir_default() -> Path:
    from testbed import resources

    return resources.scenarios_dir() / "tuned"


def read_tuned(controller: str, tuned_dir: str | Path | None = None) -> Optional[dict]:
    """The tuned file of a controller (``TUNED_DIR/<controller>.yaml``), or None."""
    p = Path(tuned_dir or tuned_dir_default()) / f"{controller}.yaml"
    if not p.is_file():
        return None
    data = load_yaml(p, TuneError, "a tuned-settings YAML") or {}
    if not isinstance(data, dict) or data.get("controller") != controller:
        raise TuneError(f"{p}: not a tuned-settings file for '{controller}'")
    return data


def tuned_overrides(scenario: str, overrides: list[str] | None = None,
                    tuned_dir: str | Path | None = None) -> tuple[list[str], list[str]]:
    """(overrides that give every vessel its controller's tuned settings, controllers without a
    tuned file). Settings the scenario itself sets are overridden field by field; the lag rule
    of the tuned file's ``lag_aware`` is applied on plants with thruster dynamics."""
    from testbed.scenario.schema import load

    sc, _ = load(scenario, list(overrides or []))
    out, missing, lag = [], [], False
    for v in sc.vessels:
        name = v.controller.name
        if not name or ":" in name:
            continue
        data = read_tuned(name, tuned_dir)
        if data is None:
            if name not in missing:
                missing.append(name)
            continue
        out += settings_overrides(v.name, data.get("settings") or {})
        lag = lag or bool(data.get("lag_aware", False))
    if lag:
        sc2, _ = load(scenario, list(overrides or []) + out)
        out += lag_overrides(sc2)
    return out, missing


# --------------------------------------------------------------------------- loading

def load_spec(path: str | Path) -> tuple[TuneSpec, str]:
    path = Path(path)
    text = read_text(path, TuneError, "a tuning spec YAML")
    data = parse_yaml(text, path, TuneError)
    if not isinstance(data, dict):
        raise TuneError(f"{path}: expected a mapping at the top level")
    try:
        spec = TuneSpec.model_validate(data)
    except ValidationError as exc:
        from testbed.scenario.schema import describe_validation_error

        raise TuneError(f"{path}: {describe_validation_error(exc, 'top level')}") from None
    for c, params in spec.controllers.items():
        try:
            defaults = default_settings(c)
        except Exception as exc:
            raise TuneError(f"{path}: controllers.{c}: {exc}") from None
        for i, p in enumerate(params):
            for key in p.key_list:
                try:
                    _element_keys(key, defaults)
                except KeyError as exc:
                    raise TuneError(f"{path}: controllers.{c}.{i}.keys: {exc.args[0]}") from None
    return spec, text


def default_spec_path() -> Path:
    from testbed import resources

    return resources.scenarios_dir() / "tuning" / "tune.yaml"


# --------------------------------------------------------------------------- objective

def _run_violation(k: dict, status: str) -> float:
    v = 0.0
    if status != "ok":
        v += 10.0
    ms, ds = k.get("min_separation"), k.get("d_safe")
    if ms is not None and ds is not None and math.isfinite(ms) and ms < ds:
        v += ds - ms
    for c in ("vessel_contacts", "wall_contacts", "obstacle_contacts"):
        v += float(k.get(c) or 0)
    return v


def kpi_floors(ref_runs: list[dict], fraction: float) -> dict[str, float]:
    from testbed.sim.kpis import KPI_NAMES

    out = {}
    for name in KPI_NAMES:
        vals = [vk.get(name) for k in ref_runs for vk in k.get("vessels", {}).values()]
        vals = [float(x) for x in vals if x is not None and math.isfinite(x) and x > 1e-12]
        out[name] = fraction * float(np.median(vals)) if vals else 0.0
    return out


def kpi_ratios(kpis: dict, ref: dict, floors: dict[str, float]) -> list[float]:
    """KPI / max(reference, floor) over vessels and KPIs; a reference of 0 is left out; a
    KPI that is missing or not finite counts as 10 (the run did not produce it)."""
    from testbed.sim.kpis import KPI_NAMES

    out = []
    for v, rk in ref.get("vessels", {}).items():
        ck = kpis.get("vessels", {}).get(v, {})
        for name in KPI_NAMES:
            b = rk.get(name)
            if b is None or not math.isfinite(b) or b <= 1e-12:
                continue
            a = ck.get(name)
            out.append(10.0 if a is None or not math.isfinite(a) else float(a) / max(float(b), floors[name]))
    return out


# ------------------------------------------------------------------------------ tune

@dataclasses.dataclass
class TuneResult:
    controller: str
    out_dir: Path
    complete: bool
    candidates: list[dict]
    best: Optional[dict]
    default: Optional[dict]
    runs_planned: int
    runs_ran: int               # runs computed in this call
    runs_skipped: int           # runs found finished (resume)
    wall_time_s: float
    tuned_path: Optional[Path]
    run_ids: set = dataclasses.field(default_factory=set)   # every run of this tune (incl. reference)


def _study_yaml(name: str, scen_paths: list[str], cases: list[dict], seeds, extra_overrides: list[str]) -> str:
    st = {"name": name,
          "description": "generated by testbed tune (testbed/studies/tune.py); rerunnable with testbed sweep",
          "scenarios": scen_paths, "controllers": cases, "design": {"kind": "cases"},
          "overrides": list(extra_overrides),
          "metrics": [{"name": "control_rmse", "path": "vessels.*.control_rmse", "agg": "mean"},
                      {"name": "thrust_change", "path": "vessels.*.thrust_change", "agg": "mean"},
                      {"name": "min_separation", "path": "min_separation", "agg": "min"}],
          "thresholds": ["min_separation >= d_safe", "vessel_contacts == 0", "wall_contacts == 0",
                         "obstacle_contacts == 0"],
          "mcap": "none"}
    if seeds is not None:
        st["seeds"] = list(seeds)
    return yaml.safe_dump(st, sort_keys=False)


def _write_if_changed(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.is_file() or path.read_text() != text:
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(text)
        tmp.replace(path)


def _wrappers(spec: TuneSpec, spec_path: Path, controller: str, folder: Path,
              extra: list[str]) -> tuple[list[str], dict[str, bool]]:
    """Standalone scenario files: each tuning scenario with ``controller`` on every vessel
    (and the lag rule); returns (paths, {stem: field plant?})."""
    from testbed.scenario.schema import ScenarioError, load

    paths, field = [], {}
    for i, s in enumerate(spec.scenarios):
        src = Path(s) if Path(s).is_absolute() else spec_path.parent / s
        try:
            sc0, _ = load(str(src), extra)
            ov = list(extra) + [f"vessels.{v.name}.controller.name={controller}" for v in sc0.vessels]
            ov += [f"vessels.{v.name}.controller.settings={{}}" for v in sc0.vessels]
            sc1, _ = load(str(src), ov)
            if spec.lag_aware:
                ov += lag_overrides(sc1)
            sc2, text = load(str(src), ov)
        except ScenarioError as exc:
            raise TuneError(f"{spec_path}: scenarios.{i}: {exc}") from None
        p = folder / f"{src.stem}.yaml"
        _write_if_changed(p, f"# generated by testbed tune from {src.name}: {controller} on every vessel\n" + text)
        paths.append(str(p))
        field[src.stem] = thruster_lag(sc2) is not None or sc2.plant.fidelity == "field"
    return paths, field


def tune(controller: str, out_dir: str | Path, spec_path: str | Path | None = None, budget: int | None = None,
         workers: int | None = None, scheduler: Any = None, seeds: list[int] | None = None,
         duration: float | None = None, warmup: float | None = None, tuned_dir: str | Path | None = None,
         max_runs: int | None = None, progress: bool = True, echo=print, command: str = "") -> TuneResult:
    """Tune one controller (module docstring). ``max_runs`` caps the runs computed in this
    call (the rest on the next call, which skips every finished run). Raises TuneError for bad
    input before anything runs."""
    from scipy.stats import qmc

    from testbed.studies.study import StudyError
    from testbed.studies.sweep import sweep

    t_start = time.perf_counter()
    spec_path = Path(spec_path or default_spec_path())
    spec, spec_text = load_spec(spec_path)
    if controller not in spec.controllers:
        raise TuneError(f"{spec_path}: controllers: no parameters for '{controller}'; "
                        f"tunable: {', '.join(sorted(spec.controllers))}")
    if seeds is not None:
        spec = spec.model_copy(update={"seeds": list(seeds)})
    if budget is not None:
        if budget < 1:
            raise TuneError(f"--budget {budget}: must be >= 1")
        spec = spec.model_copy(update={"budget": int(budget)})
    if duration is not None and not duration > 0:
        raise TuneError(f"--duration {duration}: must be > 0 s")
    extra = []
    if duration is not None:
        extra.append(f"timing.duration={float(duration)!r}")
        w = warmup if warmup is not None else min(30.0, duration / 3.0)
        extra.append(f"timing.kpi_warmup={float(w)!r}")
    elif warmup is not None:
        extra.append(f"timing.kpi_warmup={float(warmup)!r}")
    params = spec.controllers[controller]
    d = len(params)
    root = Path(out_dir)
    out_dir = root / controller
    out_dir.mkdir(parents=True, exist_ok=True)
    scen_paths, field = _wrappers(spec, spec_path, controller, out_dir / "scenarios", extra)
    ref_paths, _ = _wrappers(spec, spec_path, spec.reference, root / "reference" / "scenarios", extra)
    n_seeds = len(spec.seeds) if spec.seeds is not None else 1
    per = len(scen_paths) * n_seeds
    n_cand = max(1, spec.budget // per)
    n0 = max(1, min(n_cand, int(round(spec.initial_fraction * n_cand))))
    db_dir = root / "sweep"          # one records database for every controller's tune
    left = [max_runs] if max_runs is not None else [None]
    counts = {"planned": 0, "ran": 0, "skipped": 0}
    run_ids: set[str] = set()

    def run_study(name: str, paths: list[str], cases: list[dict], folder: Path) -> tuple[bool, dict]:
        rel = [str(Path(p).resolve()) for p in paths]
        text = _study_yaml(name, rel, cases, spec.seeds, [])
        sp = folder / f"{name}.yaml"
        _write_if_changed(sp, text)
        cap = left[0]
        if cap is not None and cap <= 0:
            return False, {}
        try:
            res = sweep(sp, db_dir, workers=workers, scheduler=scheduler, progress=progress, max_runs=cap)
        except StudyError as exc:
            raise TuneError(str(exc)) from None
        if res.interrupted:                          # Ctrl-C / SIGTERM: stop; a rerun resumes
            raise KeyboardInterrupt(res.interrupted)
        counts["planned"] += res.unique
        counts["ran"] += res.ran
        counts["skipped"] += res.skipped
        run_ids.update(r["run_id"] for r in res.records)
        if cap is not None:
            left[0] = cap - res.ran
        by = {}
        for r in res.records:       # the plan's label: <scenario>/<case>/<point>/s<seed>
            scen, case, _, seed = r["label"].rsplit("/", 3)
            by[(case, scen, int(seed[1:]))] = r
        return res.complete, by

    # reference: the hand-set reference controller on every tuning scenario and seed
    ok, ref_recs = run_study("reference", ref_paths, [{"name": "reference"}], root / "reference")
    candidates: list[dict] = []
    result_dir_files = {"tune_json": out_dir / "tune.json"}

    def finish(complete: bool, tuned_path=None) -> TuneResult:
        best = min(candidates, key=lambda c: c["score"]) if candidates and all(
            "score" in c for c in candidates) else None
        default = candidates[0] if candidates and "score" in candidates[0] else None
        res = TuneResult(controller, out_dir, complete, candidates, best, default,
                         counts["planned"], counts["ran"], counts["skipped"],
                         time.perf_counter() - t_start, tuned_path, set(run_ids))
        _write_json(result_dir_files["tune_json"], {
            "controller": controller, "spec": spec.model_dump(mode="json"), "spec_path": str(spec_path),
            "complete": complete, "candidates": candidates, "best": best and best["label"],
            "budget": spec.budget, "candidates_planned": n_cand, "runs_per_candidate": per,
            "wall_time_s": res.wall_time_s})
        return res

    if not ok:
        echo(f"tune {controller}: reference runs incomplete; rerun the same command to resume")
        return finish(False)
    ref_kpis = {(s, e): r["kpis"] for (c, s, e), r in ref_recs.items()}
    floors = kpi_floors(list(ref_kpis.values()), spec.floor_fraction)

    def score(label: str, recs: dict) -> dict:
        ratios, per_s, viol, runs = [], {}, 0.0, 0
        for (c, s, e), r in recs.items():
            if c != label:
                continue
            runs += 1
            k = r["kpis"] or {}
            viol += _run_violation(k, r["status"])
            rr = kpi_ratios(k, ref_kpis.get((s, e), {}), floors) if r["status"] != "error" else [10.0]
            ratios += rr
            per_s.setdefault(s, []).extend(rr)
        J = float(np.mean(ratios)) if ratios else math.inf
        nom = [x for s, v in per_s.items() if not field.get(s, False) for x in v]
        fld = [x for s, v in per_s.items() if field.get(s, False) for x in v]
        feasible = viol == 0.0 and runs == per
        return {"J": J, "J_nominal": float(np.mean(nom)) if nom else None,
                "J_field": float(np.mean(fld)) if fld else None,
                "J_by_scenario": {s: float(np.mean(v)) for s, v in per_s.items()},
                "violation": viol, "feasible": feasible,
                "score": J if feasible else 100.0 + 10.0 * viol + min(J, 1e6)}

    def evaluate(rnd: int, xs: list[np.ndarray], default_first: bool) -> bool:
        cases = []
        for j, x in enumerate(xs):
            label = f"c{len(candidates):03d}"
            if default_first and j == 0:
                values, changes = {p.name: None for p in params}, {}
            else:
                values, changes = candidate_settings(controller, params, x)
            cand = {"label": label, "round": rnd, "x": [float(v) for v in x], "values": values,
                    "settings": changes}
            candidates.append(cand)
            cases.append({"name": label, "overrides": settings_overrides("all", changes)})
        ok, recs = run_study(f"round_{rnd:02d}", scen_paths, cases, out_dir / "rounds")
        if not ok:
            return False
        for c in candidates[-len(xs):]:
            c.update(score(c["label"], recs))
        return True

    # round 0: the defaults + a scrambled Latin hypercube
    x_def = default_position(controller, params)
    xs = [x_def]
    if n0 > 1:
        xs += list(qmc.LatinHypercube(d=d, seed=spec.design_seed).random(n0 - 1))
    if not evaluate(0, xs, True):
        echo(f"tune {controller}: interrupted in round 0; rerun the same command to resume")
        return finish(False)
    sigma, rnd = spec.sigma0, 0
    while len(candidates) < n_cand:
        rnd += 1
        inc = min(candidates, key=lambda c: c["score"])
        rng = np.random.default_rng([spec.design_seed, rnd])
        lam = min(spec.batch, n_cand - len(candidates))
        x_inc = np.asarray(inc["x"])
        xs = [np.clip(x_inc + sigma * rng.standard_normal(d), 0.0, 1.0) for _ in range(lam)]
        if not evaluate(rnd, xs, False):
            echo(f"tune {controller}: interrupted in round {rnd}; rerun the same command to resume")
            return finish(False)
        best_new = min(c["score"] for c in candidates[-lam:])
        sigma = min(0.5, sigma * 1.5) if best_new < inc["score"] else max(0.02, sigma * 0.6)
    res = finish(True)
    res.tuned_path = write_tuned(res, spec, spec_path, tuned_dir, command, workers, extra)
    write_report(res, spec)
    return res


def _write_json(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=float, allow_nan=True))
    tmp.replace(path)


def _code_versions(db_path: Path, run_ids: set[str]) -> list[str]:
    import sqlite3

    con = sqlite3.connect(db_path)
    try:
        return sorted({cv for rid, cv in con.execute("SELECT run_id, code_version FROM records")
                       if rid in run_ids})
    finally:
        con.close()


def write_tuned(res: TuneResult, spec: TuneSpec, spec_path: Path, tuned_dir, command: str, workers,
                extra: list[str]) -> Path:
    best = res.best
    draws = [{"label": c["label"], "J": round(c["J"], 5),
              "J_nominal": None if c["J_nominal"] is None else round(c["J_nominal"], 5),
              "J_field": None if c["J_field"] is None else round(c["J_field"], 5)}
             for c in sorted(res.candidates, key=lambda c: c["score"]) if c["feasible"]]
    data = {
        "controller": res.controller,
        "settings": best["settings"],
        "lag_aware": spec.lag_aware,
        "provenance": {
            "tool": "testbed tune (testbed/studies/tune.py)",
            "command": command or f"testbed tune {res.controller}",
            "method": "hand-set defaults + scrambled Latin hypercube (scipy.stats.qmc, seed "
                      f"{spec.design_seed}) for {spec.initial_fraction:.0%} of the candidates, then a (1+{spec.batch}) "
                      f"evolution strategy in the unit cube (sigma0 {spec.sigma0}, x1.5 / x0.6)",
            "budget_runs": spec.budget,
            "runs_per_candidate": len(spec.scenarios) * (len(spec.seeds) if spec.seeds else 1),
            "candidates": len(res.candidates),
            "feasible_candidates": sum(1 for c in res.candidates if c["feasible"]),
            "scenarios": [str(Path(s).name) for s in spec.scenarios],
            "seeds": spec.seeds if spec.seeds is not None else "each scenario's own",
            "overrides": extra,
            "objective": f"mean of KPI / max(reference, floor) over every (scenario, seed, vessel, KPI eq. 33-37), "
                         f"reference = hand-set {spec.reference} on the same scenario and seed, floor = "
                         f"{spec.floor_fraction} x the reference KPI's median",
            "constraints": "status ok, min_separation >= d_safe, no vessel/wall/obstacle contact in every run",
            "best": {"label": best["label"], "J": best["J"], "J_nominal": best["J_nominal"],
                     "J_field": best["J_field"], "feasible": best["feasible"], "values": best["values"]},
            "hand_set": None if res.default is None else {
                "J": res.default["J"], "J_nominal": res.default["J_nominal"], "J_field": res.default["J_field"],
                "feasible": res.default["feasible"]},
            "date": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
            "code_version": _code_versions(res.out_dir.parent / "sweep" / "records.sqlite", res.run_ids),
            "wall_time_s": round(res.wall_time_s, 1),
            "workers": workers,
            "spec": str(spec_path.name),
        },
        "draws": draws,
    }
    p = Path(tuned_dir or tuned_dir_default()) / f"{res.controller}.yaml"
    head = (f"# Tuned settings of {res.controller}: written by `testbed tune {res.controller}`; do not edit by\n"
            f"# hand (rerun the tune). `testbed run --tuned` and `testbed reproduce` apply `settings` to every\n"
            f"# vessel sailing {res.controller}; `draws` are the scores of every feasible candidate.\n")
    _write_if_changed(p, head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=110))
    return p


def write_report(res: TuneResult, spec: TuneSpec) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cs = res.candidates
    fig, ax = plt.subplots(figsize=(7, 3.6))
    sc = [min(c["score"], 150.0) for c in cs]
    ax.plot(range(len(cs)), sc, "o", ms=4, color="0.5", label="candidate (infeasible clipped at 150)")
    ax.plot(range(len(cs)), np.minimum.accumulate(sc), "-", color="C0", label="best so far")
    ax.set_xlabel("candidate")
    ax.set_ylabel("score (mean normalised KPI)")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    ax.set_title(f"testbed tune {res.controller}")
    fig.tight_layout()
    fig.savefig(res.out_dir / "convergence.png", dpi=100)
    plt.close(fig)
    b, d = res.best, res.default
    lines = [f"# testbed tune {res.controller}", "",
             f"{len(cs)} candidates x {len(spec.scenarios) * (len(spec.seeds) if spec.seeds else 1)} runs "
             f"(budget {spec.budget} runs), {sum(c['feasible'] for c in cs)} feasible; wall time "
             f"{res.wall_time_s:.0f} s; tuned file `{res.tuned_path}`.", "",
             "| | score | J | J nominal | J field | feasible |", "|---|---|---|---|---|---|"]
    for name, c in (("hand-set", d), ("tuned", b)):
        if c:
            lines.append(f"| {name} ({c['label']}) | {c['score']:.3f} | {c['J']:.3f} | "
                         f"{c['J_nominal'] if c['J_nominal'] is None else round(c['J_nominal'], 3)} | "
                         f"{c['J_field'] if c['J_field'] is None else round(c['J_field'], 3)} | {c['feasible']} |")
    lines += ["", "Tuned values: " + ", ".join(f"`{k}` = {v:.4g}" if isinstance(v, float) else f"`{k}` = {v}"
                                             for k, v in (b["values"] or {}).items()), "",
              "![convergence](convergence.png)", "",
              "| candidate | round | score | J | " + " | ".join(p.name for p in spec.controllers[res.controller]) + " |",
              "|---" * (4 + len(spec.controllers[res.controller])) + "|"]
    for c in sorted(cs, key=lambda c: c["score"]):
        vals = " | ".join("default" if c["values"][p.name] is None else
                          (f"{c['values'][p.name]:.4g}" if isinstance(c["values"][p.name], float)
                           else str(c["values"][p.name])) for p in spec.controllers[res.controller])
        lines.append(f"| {c['label']} | {c['round']} | {c['score']:.3f} | {c['J']:.3f} | {vals} |")
    p = res.out_dir / "report.md"
    p.write_text("\n".join(lines) + "\n")
    return p
