"""Scenario files: YAML in scenarios/, validated by a strict pydantic schema.

A scenario may ``extends:`` one or more files (paths relative to it); they are merged
first (mappings deep-merged, later wins; lists of named mappings such as ``vessels``
merged item by item by ``name``; other lists replaced), so the common parts of the test
matrix live in ``scenarios/common/`` and are not repeated in eleven files. ``--set
dotted.key=value`` overrides (``vessels.1.controller.settings.horizon=8``) are applied to
the merged mapping before validation, so they are checked like the file.

Units are SI and angles radians; positions NED. Every field's unit is in its description
(``testbed schema`` exports the JSON Schema for editors).
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any, Literal, Optional

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from testbed import resources
from testbed.errors import TestbedError, load_yaml, read_text


class ScenarioError(TestbedError):
    """Bad scenario input: the message names the file and the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class CircleSpec(_Strict):
    center: tuple[float, float] = Field(description="Centre [x, y], NED, m")
    radius: float = Field(gt=0, description="Radius, m")


class ObstacleSpec(_Strict):
    name: str = Field(description="Unique name")
    polygon: Optional[list[tuple[float, float]]] = Field(None, description="Outline [[x, y], ...], NED, m")
    circle: Optional[CircleSpec] = Field(None, description="Circle, NED, m")

    @model_validator(mode="after")
    def _one_shape(self):
        if (self.polygon is None) == (self.circle is None):
            raise ValueError("give exactly one of 'polygon' or 'circle'")
        if self.polygon is not None and len(self.polygon) < 3:
            raise ValueError("polygon needs at least 3 points")
        return self


class MapSpec(_Strict):
    name: str = Field(description="Map in scenarios/maps/ (e.g. marineterrein, canal_bridge) or 'open_water'")
    obstacles: list[ObstacleSpec] = Field(default_factory=list,
                                          description="Extra static obstacles of this scenario")


class RouteSpec(_Strict):
    waypoints: list[tuple[float, float]] = Field(min_length=2, description="Leader's waypoints [[x, y], ...], NED, m")
    speed: float = Field(gt=0, le=3.0, description="Desired surge speed along the route, m/s")
    closed: bool = Field(False, description="True: the route loops back to the first waypoint")


class InitialState(_Strict):
    x: float = Field(0.0, description="North, m")
    y: float = Field(0.0, description="East, m")
    psi: float = Field(0.0, description="Heading, rad, clockwise from north")
    u: float = Field(0.0, description="Surge speed, m/s")
    v: float = Field(0.0, description="Sway speed, m/s")
    r: float = Field(0.0, description="Yaw rate, rad/s")


class FormationChange(_Strict):
    t: float = Field(ge=0, description="Time the change is commanded, s")
    headway: Optional[float] = Field(None, ge=0, description="New headway t1j, s")
    offset: Optional[float] = Field(None, description="New lateral offset y1j, m (+ starboard)")


class FormationSpec(_Strict):
    headway: float = Field(5.0, ge=0, description="Headway t1j behind the leader, s (eq. 14)")
    offset: float = Field(2.0, description="Lateral offset y1j from the leader's track, m, + = starboard (eq. 16)")
    changes: list[FormationChange] = Field(default_factory=list,
                                           description="Dynamic formation: changes over time (rate-limited)")


class ControllerSpec(_Strict):
    """Which controller a vessel sails: a registry name, ``package.module:ClassName``, or a
    class in a Python file next to the scenario (controllers/registry.py explains each)."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)
    name: Optional[str] = Field(None, description="Controller: a built-in (pi, nmpc, flmpc), an installed plug-in "
                                                  "(entry-point group roboat_testbed.controllers) or "
                                                  "'package.module:ClassName'")
    file: Optional[str] = Field(None, description="A Python file holding the controller class (outside code), "
                                                  "relative to the scenario file that names it; needs 'class'")
    class_: Optional[str] = Field(None, alias="class", description="Class name in 'file'")
    settings: dict[str, Any] = Field(default_factory=dict,
                                     description="Controller settings (fields of its Settings dataclass, or a "
                                                 "plain mapping for a class without one)")

    @model_validator(mode="after")
    def _one_source(self):
        if self.file is None and self.class_ is not None:
            raise ValueError("'class' needs 'file' (or give name: 'package.module:ClassName')")
        if (self.name is None) == (self.file is None):
            raise ValueError("give exactly one of 'name' or 'file' (with 'class')")
        if self.file is not None and not (self.class_ and self.class_.isidentifier()):
            raise ValueError("'file' needs 'class': the name of the controller class in it")
        return self

    def spec(self) -> str:
        """The registry spec: the name, or 'file.py:ClassName'."""
        return self.name if self.name is not None else f"{self.file}:{self.class_}"


_PARAM_FIELDS = ("m11", "m22", "m33", "Xu", "Yv", "Nr", "a", "b", "thrust_min", "thrust_max",
                 "rigid_mass", "hull_length", "hull_beam", "hull_height", "draft", "Xuu", "crossflow_cd")


class VesselSpec(_Strict):
    name: str = Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$", description="Unique vessel name")
    model: str = Field("roboat", description="Vessel model folder in models/")
    role: Literal["leader", "follower"] = Field(description="Formation role")
    initial: InitialState = Field(default_factory=InitialState, description="Initial state, NED")
    controller: ControllerSpec = Field(description="Low-level controller")
    local_planner: bool = Field(True, description="MILP local planner on for this vessel")
    formation: Optional[FormationSpec] = Field(None, description="Followers: headway and offset to the leader")
    route: Optional[RouteSpec] = Field(None, description="Leaders: this leader's own route (several fleets); "
                                                         "default: the scenario's 'route'")
    leader: Optional[str] = Field(None, description="Followers: the leader this vessel follows (its fleet); "
                                                    "required when the scenario has several leaders")
    plant_params: dict[str, float] = Field(default_factory=dict,
                                           description="Plant parameter overrides (model mismatch), SI units")
    design_params: dict[str, float] = Field(default_factory=dict,
                                            description="Controller design-model overrides, SI units")
    design_model: Optional[str] = Field(
        None, description="params.json of an identified model (testbed identify): its keys (m11, m22, m33, "
                          "Xu, Yv, Nr, ...) replace the params.yaml values of the controllers' design model; "
                          "design_params apply on top. Path relative to the scenario file that names it "
                          "(--set: to the current directory)")

    @field_validator("plant_params", "design_params")
    @classmethod
    def _known_params(cls, v: dict[str, float]):
        for k, val in v.items():
            if k not in _PARAM_FIELDS:
                raise ValueError(f"unknown parameter '{k}'; allowed: {', '.join(_PARAM_FIELDS)}")
            if not math.isfinite(val):
                raise ValueError(f"{k} = {val}: must be finite")
            if k in ("m11", "m22", "m33", "a", "b", "rigid_mass", "hull_length", "hull_beam",
                     "hull_height", "draft") and not val > 0:
                raise ValueError(f"{k} = {val}: must be > 0")
            if k in ("Xu", "Yv", "Nr", "Xuu", "crossflow_cd") and val < 0:
                raise ValueError(f"{k} = {val}: must be >= 0")
        return v


class GuidanceSpec(_Strict):
    d_safe: float = Field(1.5, gt=0, description="Safety distance between vessels and to obstacles, m (eq. 10)")
    local_planner: dict[str, Any] = Field(default_factory=dict, description="LocalPlannerSettings fields")
    leader: dict[str, Any] = Field(default_factory=dict, description="LeaderSettings fields")
    follower: dict[str, Any] = Field(default_factory=dict, description="FollowerSettings fields")
    agent: dict[str, Any] = Field(default_factory=dict, description="AgentSettings fields (plan horizon, "
                                  "message age, neighbour margin; local_planner is per vessel)")
    point_spacing: float = Field(1.0, gt=0, description="Spacing of wall/obstacle point masses, m")


class TimingSpec(_Strict):
    physics_dt: float = Field(0.004, gt=0, description="Physics step, s")
    control_period: float = Field(0.5, gt=0, description="Guidance and control period, s (a whole multiple of physics_dt)")
    duration: float = Field(gt=0, description="Simulated duration, s")
    kpi_warmup: float = Field(60.0, ge=0, description="KPIs ignore the first kpi_warmup seconds, s")
    log_rate: float = Field(10.0, gt=0, description="State logging rate, Hz")

    @model_validator(mode="after")
    def _multiple(self):
        ratio = self.control_period / self.physics_dt
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise ValueError(f"control_period {self.control_period} s is not a whole multiple of "
                             f"physics_dt {self.physics_dt} s")
        return self


class ThrusterFaultSpec(_Strict):
    t: float = Field(ge=0, description="Time the fault occurs, s")
    vessel: str = Field(description="Vessel name")
    thruster: int = Field(ge=1, le=4, description="Thruster 1..4 (eq. 32 order)")
    kind: Literal["dead", "stuck", "gain", "ok"] = Field(description="dead: no thrust; stuck: holds its thrust; gain: reduced gain; ok: repaired")
    gain: float = Field(1.0, gt=0, description="Thrust gain for kind 'gain', -")
    report_delay: Optional[float] = Field(
        0.5, ge=0, description="Time after the fault at which the vessel's agent is told (its motor driver's fault "
                               "flag), s; taken at the first control instant after it; null = never told (a "
                               "fault the vessel does not know about)")


class SolverFaultSpec(_Strict):
    t0: float = Field(ge=0, description="Start of the forced solver failure, s")
    t1: float = Field(gt=0, description="End of the forced solver failure, s")
    vessel: str = Field(description="Vessel whose controller is made to fail")


_Component = Optional[Any]


class PlantSpec(_Strict):
    fidelity: Literal["nominal", "field"] = Field(
        "nominal", description="Preset: nominal (Table I exactly) or field (the E tests' conditions: wind, "
                               "current, RTK-GNSS/compass/gyro with an EKF, thruster lag)")
    quadratic_damping: bool = Field(False, description="Quadratic surge and cross-flow drag (off in nominal)")
    compute_in_the_loop: bool = Field(False, description="Measured solve time delays when new thrust takes effect")
    current: _Component = Field(None, description="Water current {kind: uniform, speed m/s, direction rad (toward)} "
                                                  "or {kind: canal, CanalCurrentSettings...}; false = off")
    wind: _Component = Field(None, description="WindSettings fields (mean_speed m/s, direction_from rad, gusts...); false = off")
    waves: _Component = Field(None, description="WaveSettings fields (hs m, tp s, ...; wakes: [WakeEvent...]); false = off")
    bank: _Component = Field(None, description="BankSettings fields (bank suction near quays); false = off")
    thrusters: _Component = Field(None, description="ThrusterSettings fields (time_constant s, rate_limit N/s, deadband N, "
                                                    "reverse_gain, gain); false = ideal thrusters")
    sensors: _Component = Field(None, description="{gnss: rtk|standard|{...}, gnss_dropouts: [[t0, t1] s], compass, gyro, ekf, integrity: {EKF settings}|true|false}; "
                                                  "agents get the EKF estimate, never the true state; false = off")
    comm: _Component = Field(None, description="LinkSettings fields (delay s, jitter s, loss_prob, p_gb, p_bg, loss_good, "
                                               "loss_bad, max_rate Hz) + sender_outages {vessel: [[t0, t1]]}; false = ideal")
    thruster_faults: list[ThrusterFaultSpec] = Field(default_factory=list, description="Scheduled thruster faults")
    solver_faults: list[SolverFaultSpec] = Field(default_factory=list, description="Forced controller failures")
    disturbance_period: float = Field(0.1, gt=0, description="Update period of wrenches and currents, s "
                                                            "(waves use at most 0.05 s)")

    @field_validator("current", "wind", "waves", "bank", "thrusters", "sensors", "comm")
    @classmethod
    def _component(cls, v):
        if v is None or v is False or isinstance(v, dict):
            return v
        raise ValueError("expected a mapping of settings, or false to switch it off")


class OutputsSpec(_Strict):
    mcap: bool = Field(True, description="Write run.mcap")
    plots: bool = Field(True, description="Write the plots")
    video: bool = Field(False, description="Render video.mp4 at the end")


class Scenario(_Strict):
    name: str = Field(description="Scenario name")
    description: str = Field("", description="What the scenario tests")
    map: MapSpec = Field(description="Canal map and extra obstacles")
    route: Optional[RouteSpec] = Field(None, description="Leader's route: the route of every leader without "
                                                         "its own vessels[i].route")
    vessels: list[VesselSpec] = Field(min_length=1, description="Vessels: one or more leaders (one per fleet), "
                                                                "each with a route, and their followers")
    guidance: GuidanceSpec = Field(default_factory=GuidanceSpec, description="Guidance settings")
    timing: TimingSpec = Field(description="Timing")
    plant: PlantSpec = Field(default_factory=PlantSpec, description="Plant fidelity")
    seed: int = Field(0, ge=0, description="Seed of the run's numpy Generator")
    outputs: OutputsSpec = Field(default_factory=OutputsSpec, description="What the run writes")

    @model_validator(mode="after")
    def _roles(self):
        names = [v.name for v in self.vessels]
        if len(set(names)) != len(names):
            raise ValueError(f"vessel names must be unique: {names}")
        leaders = [v.name for v in self.vessels if v.role == "leader"]
        if not leaders:
            raise ValueError("at least one vessel must have role 'leader'")
        for i, v in enumerate(self.vessels):
            if v.role == "leader":
                if v.leader is not None:
                    raise ValueError(f"vessels.{i}.leader: a leader follows no one (give it no 'leader')")
                if v.route is None and self.route is None:
                    raise ValueError(f"vessels.{i}.route: leader '{v.name}' has no route (give the scenario a "
                                     "'route' or the leader its own)")
            else:
                if v.route is not None:
                    raise ValueError(f"vessels.{i}.route: only leaders have a route; follower '{v.name}' "
                                     "follows its leader")
                if v.leader is None and len(leaders) > 1:
                    raise ValueError(f"vessels.{i}.leader: the scenario has several leaders {leaders}; name the "
                                     f"one follower '{v.name}' follows")
                if v.leader is not None and v.leader not in leaders:
                    raise ValueError(f"vessels.{i}.leader: '{v.leader}' is not a leader; leaders: {leaders}")
        return self

    @property
    def leader(self) -> VesselSpec:
        """The (first) leader."""
        return next(v for v in self.vessels if v.role == "leader")

    @property
    def leaders(self) -> list[VesselSpec]:
        return [v for v in self.vessels if v.role == "leader"]

    def route_of(self, v: VesselSpec) -> RouteSpec:
        """A leader's route: its own, else the scenario's."""
        return v.route if v.route is not None else self.route

    def leader_of(self, v: VesselSpec) -> str:
        """The name of the leader of a vessel's fleet (a leader's is its own)."""
        if v.role == "leader":
            return v.name
        return v.leader if v.leader is not None else self.leader.name

    def fleets(self) -> dict[str, str]:
        """vessel -> the leader of its fleet."""
        return {v.name: self.leader_of(v) for v in self.vessels}

    def routes(self) -> dict[str, RouteSpec]:
        """leader -> its route."""
        return {v.name: self.route_of(v) for v in self.leaders}


# --------------------------------------------------------------------------------------
# loading

def registry() -> dict[str, Path]:
    """Scenario name -> file, for every scenario YAML in scenarios/ (not common/ or studies/)."""
    base = resources.scenarios_dir()
    out = {}
    for p in sorted(base.glob("*.yaml")):
        out[p.stem] = p
    return out


def resolve(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise ScenarioError(f"{p}: {'is a folder, not' if p.is_dir() else 'no such'} scenario file")
        return p
    reg = registry()
    if name_or_path not in reg:
        raise ScenarioError(f"unknown scenario '{name_or_path}'; registered: {', '.join(reg)}")
    return reg[name_or_path]


def _named_list(v) -> bool:
    return isinstance(v, list) and all(isinstance(x, dict) and "name" in x for x in v) and bool(v)


def _other_controller(base: dict, new: dict) -> bool:
    if "file" in new or "class" in new:
        return (new.get("file"), new.get("class")) != (base.get("file"), base.get("class"))
    return "name" in new and new["name"] != base.get("name")


def _deep_merge(a: dict, b: dict) -> dict:
    """Mappings merge key by key; lists of named mappings (vessels) merge item by item by
    name, keeping the base's order and appending new names; other values are replaced. A
    vessel's ``controller`` naming another controller than the base's replaces it whole."""
    out = copy.deepcopy(a)
    for k, v in b.items():
        if k == "controller" and isinstance(v, dict) and isinstance(out.get(k), dict) and _other_controller(out[k], v):
            out[k] = copy.deepcopy(v)      # another controller: the base's settings do not apply to it
        elif isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        elif _named_list(v) and _named_list(out.get(k)):
            items = {x["name"]: x for x in out[k]}
            order = [x["name"] for x in out[k]]
            for x in v:
                if x["name"] in items:
                    items[x["name"]] = _deep_merge(items[x["name"]], x)
                else:
                    items[x["name"]] = copy.deepcopy(x)
                    order.append(x["name"])
            out[k] = [items[n] for n in order]
        else:
            out[k] = copy.deepcopy(v)
    return out


def _load_raw(path: Path, seen: tuple = ()) -> dict:
    if path.resolve() in seen:
        chain = " -> ".join(p.name for p in seen + (path.resolve(),))
        raise ScenarioError(f"{path}: extends: cycle ({chain})")
    data = load_yaml(path, ScenarioError, "a scenario YAML")
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: expected a mapping at the top level (a scenario YAML), "
                            f"got {type(data).__name__ if data is not None else 'an empty file'}")
    _resolve_design_models(data, path.parent)
    ext = data.pop("extends", None)
    merged: dict = {}
    for e in ([ext] if isinstance(ext, str) else (ext or [])):
        if not isinstance(e, str):
            raise ScenarioError(f"{path}: extends: expected a file name or a list of them, got {e!r}")
        target = path.parent / e
        if not target.is_file() and not Path(e).suffix and e in registry():
            target = registry()[e]            # a registry name (e.g. extends: S3)
        if not target.is_file():
            raise ScenarioError(f"{path}: extends: '{e}': no such file next to it and no registered scenario")
        merged = _deep_merge(merged, _load_raw(target, seen + (path.resolve(),)))
    return _deep_merge(merged, data)


def _resolve_design_models(data: dict, base: Path) -> None:
    """Make every relative ``vessels[i].design_model`` path absolute against ``base`` (the
    directory of the file that names it; the current directory for --set), in place."""
    import os

    vessels = data.get("vessels") if isinstance(data, dict) else None
    if not isinstance(vessels, list):
        return
    for v in vessels:
        if isinstance(v, dict) and isinstance(v.get("design_model"), str) and v["design_model"]:
            p = Path(os.path.expanduser(v["design_model"]))
            if not p.is_absolute():
                v["design_model"] = os.path.abspath(base / p)
        c = v.get("controller") if isinstance(v, dict) else None
        if isinstance(c, dict) and isinstance(c.get("file"), str) and c["file"]:
            p = Path(os.path.expanduser(c["file"]))
            if not p.is_absolute():
                c["file"] = os.path.abspath(base / p)


DESIGN_MODEL_KEYS = ("m11", "m22", "m33", "Xu", "Yv", "Nr", "a", "b", "thrust_min", "thrust_max")
"""Keys a design-model params.json may hold: the fields of controllers.fossen.FossenParams."""
_IDENTIFICATION_ONLY = {"Xuu": "quadratic damping", "Yvv": "quadratic damping", "Nrr": "quadratic damping",
                        "k1": "thrust gain", "k2": "thrust gain", "k3": "thrust gain", "k4": "thrust gain"}


def read_design_model(path: str | Path) -> dict[str, float]:
    """The parameters of a design-model params.json (testbed identify); ValueError naming the
    file and the key when it is unreadable or holds a key the design model does not have."""
    path = Path(path)
    text = read_text(path, TestbedError, "a params.json (testbed identify)")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise TestbedError(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise TestbedError(f"{path}: expected a JSON object of parameter names to values")
    if not data:
        raise TestbedError(f"{path}: no parameters; expected some of {', '.join(DESIGN_MODEL_KEYS)}")
    out = {}
    for k, val in data.items():
        if k in _IDENTIFICATION_ONLY:
            raise TestbedError(f"{path}: key '{k}' ({_IDENTIFICATION_ONLY[k]}, an identification option) is not "
                               "part of the linear design model of controllers/fossen.py; identify without "
                               "--options, or remove the key")
        if k not in DESIGN_MODEL_KEYS:
            raise TestbedError(f"{path}: unknown key '{k}'; allowed: {', '.join(DESIGN_MODEL_KEYS)}")
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
            raise TestbedError(f"{path}: {k} = {val!r}: must be a finite number")
        out[k] = float(val)
    return out


def design_fossen_params(v: "VesselSpec"):
    """The controllers' design model of one vessel: params.yaml, then the ``design_model`` file,
    then ``design_params``. Without ``design_model`` exactly the params.yaml + design_params
    route it always was."""
    from controllers.fossen import FossenParams
    from testbed.plant.vessel_model import VesselParams

    base = VesselParams.load(v.model)
    if v.design_model is None:
        return FossenParams.from_mapping(base.replace(**v.design_params).design_mapping())
    mapping = {**base.design_mapping(), **read_design_model(v.design_model)}
    mapping.update({k: val for k, val in v.design_params.items() if k in DESIGN_MODEL_KEYS})
    try:
        return FossenParams.from_mapping(mapping, source=str(v.design_model))
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith(str(v.design_model)) else f"{v.design_model}: {msg}") from None


def _parse_value(text: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def apply_overrides(data: dict, overrides: list[str], source: str) -> dict:
    data = copy.deepcopy(data)
    for ov in overrides:
        if "=" not in ov:
            raise ScenarioError(f"--set {ov!r}: expected dotted.key=value")
        key, val = ov.split("=", 1)
        parts = key.strip().split(".")
        if not all(parts):
            raise ScenarioError(f"--set {ov!r}: empty key part in '{key}'; expected dotted.key=value")
        node: Any = data
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            if isinstance(node, list):
                try:
                    idx = int(part)
                    node[idx]
                except (ValueError, IndexError):
                    # allow selecting vessels by name
                    match = [k for k, el in enumerate(node) if isinstance(el, dict) and el.get("name") == part]
                    if not match:
                        raise ScenarioError(f"--set {key}: '{part}' is not an index or name in "
                                            f"{'.'.join(parts[:i]) or 'the scenario'}") from None
                    idx = match[0]
                if last:
                    node[idx] = _parse_value(val)
                else:
                    node = node[idx]
            elif isinstance(node, dict):
                if last:
                    node[part] = _parse_value(val)
                else:
                    node = node.setdefault(part, {})
            else:
                where = ".".join(parts[:i])
                raise ScenarioError(f"--set {key}: '{where}' is not a mapping or list")
    return data


def _format_loc(loc) -> str:
    return ".".join(str(p) for p in loc)


def describe_validation_error(exc: ValidationError, top_level: str = "") -> str:
    """One line for a pydantic error: "field.path: message (and N more)"; an unknown key
    reads "unknown field"; ``top_level`` names an error without a field path."""
    errs = exc.errors()
    e = errs[0]
    more = f" (and {len(errs) - 1} more)" if len(errs) > 1 else ""
    msg = "unknown field" if e["type"] == "extra_forbidden" else e["msg"]
    return f"{_format_loc(e['loc']) or top_level}: {msg}{more}"


def load(name_or_path: str, overrides: list[str] | None = None) -> tuple[Scenario, str]:
    """(validated scenario, merged YAML text). Raises ScenarioError naming file and field."""
    path = resolve(name_or_path)
    raw = _load_raw(path)
    raw = apply_overrides(raw, overrides or [], str(path))
    _resolve_design_models(raw, Path.cwd())
    try:
        sc = Scenario.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(f"{path}: {describe_validation_error(exc)}") from None
    check_semantics(sc, str(path))
    return sc, yaml.safe_dump(raw, sort_keys=False)


def check_semantics(sc: Scenario, source: str) -> None:
    """Checks that need the registry, the maps or the parameter files."""
    from controllers import registry as creg
    from testbed.plant.canal_map import load_map
    from testbed.plant.vessel_model import VesselParams

    cmap = build_map(sc, source)
    for i, v in enumerate(sc.vessels):
        where = "file" if v.controller.file is not None else "name"
        try:
            creg.lookup(v.controller.spec())
        except creg.ControllerSpecError as exc:
            raise ScenarioError(f"{source}: vessels.{i}.controller.{where}: {exc}") from None
        try:
            creg.make_settings(v.controller.spec(), v.controller.settings)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"{source}: vessels.{i}.controller.settings: {exc}") from None
        if v.role == "follower" and v.formation is None:
            raise ScenarioError(f"{source}: vessels.{i}.formation: required for a follower")
        try:
            base = VesselParams.load(v.model)
        except FileNotFoundError as exc:
            raise ScenarioError(f"{source}: vessels.{i}.model: {exc}") from None
        for fld in ("plant_params", "design_params"):
            try:
                base.replace(**getattr(v, fld))
            except ValueError as exc:
                raise ScenarioError(f"{source}: vessels.{i}.{fld}: {exc}") from None
        if v.design_model is not None:
            try:
                design_fossen_params(v)
            except ValueError as exc:
                raise ScenarioError(f"{source}: vessels.{i}.design_model: {exc}") from None
        if cmap.clearance((v.initial.x, v.initial.y)) < 0.5:
            raise ScenarioError(f"{source}: vessels.{i}.initial: position ({v.initial.x}, {v.initial.y}) "
                                "is inside or within 0.5 m of a wall or obstacle")
    for j, v in enumerate(sc.vessels):
        if v.role != "leader":
            continue
        where = f"vessels.{j}.route" if v.route is not None else "route"
        for i, wp in enumerate(sc.route_of(v).waypoints):
            if cmap.clearance(wp) < 0.5:
                raise ScenarioError(f"{source}: {where}.waypoints.{i}: waypoint {list(wp)} is inside or within "
                                    "0.5 m of a wall or obstacle")
    try:
        import numpy as np
        from testbed.world.environment import build_environment

        build_environment(sc, cmap, np.random.default_rng(0))
    except ValueError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    names = [v.name for v in sc.vessels]
    for i, f in enumerate(sc.plant.solver_faults):
        if f.vessel not in names:
            raise ScenarioError(f"{source}: plant.solver_faults.{i}.vessel: unknown vessel '{f.vessel}'; allowed {names}")
    if "local_planner" in sc.guidance.agent:
        raise ScenarioError(f"{source}: guidance.agent.local_planner: set per vessel "
                            "(vessels.N.local_planner: true or false), not here")
    for key, factory in (("local_planner", "LocalPlannerSettings"), ("leader", "LeaderSettings"),
                         ("follower", "FollowerSettings"), ("agent", "AgentSettings")):
        try:
            creg.make_guidance_settings(key, getattr(sc.guidance, key))
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"{source}: guidance.{key}: {exc}") from None


def outside_code(sc: Scenario) -> list[str]:
    """The controller specs of a scenario that run code from outside this package and its
    installed plug-ins (``package.module:Class`` or a file), one per distinct spec."""
    from controllers import registry as creg

    out = []
    for v in sc.vessels:
        spec = v.controller.spec()
        if creg.is_outside_code(spec) and spec not in out:
            out.append(spec)
    return out


def build_map(sc: Scenario, source: str = "scenario"):
    from testbed.plant.canal_map import CanalMap, MapError, Obstacle, empty_map, load_map
    import numpy as np

    try:
        base = empty_map(200.0) if sc.map.name == "open_water" else load_map(resources.map_path(sc.map.name))
    except FileNotFoundError as exc:
        raise ScenarioError(f"{source}: map.name: {exc}") from None
    except MapError as exc:
        raise ScenarioError(str(exc)) from None
    extra = []
    for o in sc.map.obstacles:
        if o.polygon is not None:
            extra.append(Obstacle(o.name, polygon=np.asarray(o.polygon, dtype=float)))
        else:
            extra.append(Obstacle(o.name, center=np.asarray(o.circle.center, dtype=float),
                                  radius=o.circle.radius))
    names = [ob.name for ob in base.obstacles] + [w.name for w in base.walls]
    for i, ob in enumerate(extra):
        if ob.name in names:
            raise ScenarioError(f"{source}: map.obstacles.{i}.name: '{ob.name}' already used in map {base.name}")
    return CanalMap(base.name, base.walls, base.obstacles + tuple(extra), base.wall_thickness,
                    base.wall_height, base.water_x, base.water_y, base.description)


def json_schema() -> dict:
    return Scenario.model_json_schema()


def schema_text() -> str:
    return json.dumps(json_schema(), indent=2)
