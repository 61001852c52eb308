"""Controller registry: a controller *spec* -> (class, settings class); agent factory.

A spec names a controller in one of four ways, tried in this order:

* a built-in name: ``pi``, ``nmpc``, ``flmpc`` (this package);
* an installed plug-in: a name registered under the entry-point group
  ``roboat_testbed.controllers`` by any installed distribution, e.g. in its pyproject.toml
  ``[project.entry-points."roboat_testbed.controllers"] lqr = "my_pkg.lqr:LQRController"``;
* ``package.module:ClassName``: any importable class;
* ``path/to/file.py:ClassName``: a class in a Python file (a scenario's
  ``controller: {file: ..., class: ...}``; relative paths are resolved by the scenario
  loader against the scenario's folder).

The last two run code that is not part of this package or of an installed plug-in
("outside code", :func:`is_outside_code`): ``testbed rerun`` refuses a log naming such
code unless told ``--trust-code``.

Constructor contract (``controllers.protocol.Controller``): ``cls(params, settings)`` with
the design model ``params`` (FossenParams) and ``settings`` validated into ``cls.Settings``
when the class has that dataclass attribute, else the plain mapping. Imported lazily.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Any, Mapping

from controllers.fossen import FossenParams

ENTRY_POINT_GROUP = "roboat_testbed.controllers"

_CONTROLLERS = {
    "pi": ("controllers.pi", "PIController", "PISettings"),
    "nmpc": ("controllers.nmpc", "NMPC", "NMPCSettings"),
    "flmpc": ("controllers.flmpc", "FLMPC", "FLMPCSettings"),
}


class ControllerSpecError(ValueError):
    """A controller spec that cannot be resolved; the message says why and what is allowed."""


def builtin_names() -> list[str]:
    return sorted(_CONTROLLERS)


def _entry_points() -> dict:
    from importlib import metadata

    try:
        eps = metadata.entry_points(group=ENTRY_POINT_GROUP)
    except Exception:     # a broken distribution's metadata must not break the registry
        return {}
    return {ep.name: ep for ep in eps if ep.name not in _CONTROLLERS}


def plugin_names() -> list[str]:
    """Names registered by installed plug-ins (entry-point group ENTRY_POINT_GROUP)."""
    return sorted(_entry_points())


def controller_names() -> list[str]:
    """Every controller that can be named without a module or file: built-ins and plug-ins."""
    return builtin_names() + plugin_names()


def is_outside_code(spec: str) -> bool:
    """True for ``module:Class`` and ``file.py:Class`` specs (code outside this package and
    its installed plug-ins)."""
    return ":" in spec


def split_spec(spec: str) -> tuple[str, str]:
    """("module or file", "ClassName") of a ``module:Class`` / ``file.py:Class`` spec."""
    target, _, cls_name = spec.rpartition(":")
    if not target or not cls_name.isidentifier():
        raise ControllerSpecError(f"controller {spec!r}: expected a name ({', '.join(controller_names())}), "
                                  "'package.module:ClassName' or 'path/to/file.py:ClassName'")
    return target, cls_name


def _load_file(path: str) -> Any:
    p = Path(path).expanduser()
    if not p.is_file():
        raise ControllerSpecError(f"controller file {str(p)!r}: no such file")
    key = "roboat_user_controller_" + hashlib.sha256(str(p.resolve()).encode()).hexdigest()[:12]
    if key in sys.modules:
        return sys.modules[key]
    spec = importlib.util.spec_from_file_location(key, p)
    if spec is None or spec.loader is None:
        raise ControllerSpecError(f"controller file {str(p)!r}: not a Python file")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[key] = mod
    try:
        spec.loader.exec_module(mod)
    except Exception as exc:
        sys.modules.pop(key, None)
        raise ControllerSpecError(f"controller file {str(p)!r}: importing it failed: "
                                  f"{type(exc).__name__}: {exc}") from None
    return mod


def _class_settings(cls) -> Any:
    scls = getattr(cls, "Settings", None)
    return scls if (isinstance(scls, type) and dataclasses.is_dataclass(scls)) else None


def lookup(name: str):
    """(controller class, settings dataclass or None) for a spec (module docstring)."""
    if not isinstance(name, str) or not name:
        raise ControllerSpecError(f"controller {name!r}: expected a non-empty string")
    if name in _CONTROLLERS:
        mod_name, cls_name, set_name = _CONTROLLERS[name]
        mod = importlib.import_module(mod_name)
        return getattr(mod, cls_name), getattr(mod, set_name)
    eps = _entry_points()
    if name in eps:
        try:
            cls = eps[name].load()
        except Exception as exc:
            raise ControllerSpecError(f"controller {name!r} (plug-in {eps[name].value}): loading failed: "
                                      f"{type(exc).__name__}: {exc}") from None
        return cls, _class_settings(cls)
    if ":" not in name:
        raise ControllerSpecError(f"unknown controller {name!r}: allowed names are {controller_names()}, "
                                  "or 'package.module:ClassName', or a file: {file: my.py, class: MyClass}")
    target, cls_name = split_spec(name)
    if target.endswith(".py") or "/" in target or "\\" in target:
        mod = _load_file(target)
    else:
        try:
            mod = importlib.import_module(target)
        except ImportError as exc:
            raise ControllerSpecError(f"controller {name!r}: cannot import module {target!r}: {exc}") from None
        except Exception as exc:
            raise ControllerSpecError(f"controller {name!r}: importing {target!r} failed: "
                                      f"{type(exc).__name__}: {exc}") from None
    cls = getattr(mod, cls_name, None)
    if not isinstance(cls, type):
        raise ControllerSpecError(f"controller {name!r}: {target!r} has no class {cls_name!r}")
    for attr in ("compute", "reset"):
        if not callable(getattr(cls, attr, None)):
            raise ControllerSpecError(f"controller {name!r}: class {cls_name} has no method {attr}() "
                                      "(see controllers.protocol.Controller)")
    return cls, _class_settings(cls)


def _settings(cls, settings):
    if cls is None:             # an outside controller without a Settings dataclass: the mapping
        if settings is not None and not isinstance(settings, Mapping):
            raise ValueError(f"controller settings: expected a mapping, got {type(settings).__name__}")
        return dict(settings or {})
    if settings is None:
        return cls()
    if isinstance(settings, cls):
        return settings
    if not isinstance(settings, Mapping):
        raise ValueError(f"settings for {cls.__name__}: expected a mapping, got {type(settings).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(settings) - names)
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown field(s) {unknown}; allowed: {sorted(names)}")
    return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in settings.items()})


def make_controller(name: str, params: FossenParams, settings: Mapping[str, Any] | None = None):
    """Build a controller from a spec with settings from a plain mapping (e.g. YAML)."""
    cls, scls = lookup(name)
    st = _settings(scls, settings)
    try:
        return cls(params, st)
    except (TypeError, ValueError) as exc:
        raise ControllerSpecError(f"controller {name!r}: {cls.__name__}(params, settings) failed: {exc}") from None


def make_navigation_settings(settings: Mapping[str, Any] | None = None):
    """Validated ``controllers.navigation.EKFSettings`` from a plain mapping."""
    from controllers.navigation import EKFSettings

    return _settings(EKFSettings, settings)


def make_agent(vessel_id: str, controller: str | Any, params: FossenParams,
               controller_settings: Mapping[str, Any] | None = None, *, role: str = "leader",
               route=None, leader_id: str | None = None, leader_settings=None,
               follower_settings=None, local_planner: bool = True, local_planner_settings=None,
               static_points=None, agent_settings=None, navigation=None, fleets=None):
    """Convenience factory for an ``Agent``.

    role "leader" needs ``route`` (a ``Route``, or a mapping {waypoints, speed, closed});
    role "follower" needs ``leader_id``. ``controller`` is a spec (module docstring) or a
    ready Controller object. Settings may be dataclass instances or plain mappings.
    ``navigation``: {"settings": EKFSettings mapping, "initial": ((x, y, psi), (u, v, r)),
    "integrity": the integrity EKF's settings mapping or None (``Navigator``)}
    gives the agent its own EKF (the vessel has sensors), or None. ``fleets``: vessel -> the
    leader of its fleet, for a follower's yield rules (``FollowerSettings.spacing = "safe"``)
    and a leader's giving way (``LeaderSettings.give_way``).
    """
    from controllers.agent import Agent, AgentSettings
    from controllers.guidance import (FollowerPlanner, FollowerSettings, LeaderPlanner,
                                      LeaderSettings, LocalPlanner, LocalPlannerSettings, Route)

    ctrl = make_controller(controller, params, controller_settings) if isinstance(controller, str) else controller
    if role == "leader":
        if route is None:
            raise ValueError("make_agent: role 'leader' needs a route")
        if isinstance(route, Mapping):
            route = Route(**route)
        guidance = LeaderPlanner(route, _settings(LeaderSettings, leader_settings), fleets=fleets,
                                 vessel_id=vessel_id)
    elif role == "follower":
        if not leader_id:
            raise ValueError("make_agent: role 'follower' needs leader_id")
        fs = dict(follower_settings) if isinstance(follower_settings, Mapping) else follower_settings
        if isinstance(fs, dict) and "slot_clearance" not in fs:
            # slots the local planner can follow exactly: its vessel separation + its margin
            lps = _settings(LocalPlannerSettings, local_planner_settings)
            fs["slot_clearance"] = float(lps.d_safe_vessel) + float(lps.margin)
        guidance = FollowerPlanner(leader_id, _settings(FollowerSettings, fs), fleets=fleets,
                                   vessel_id=vessel_id)
    else:
        raise ValueError(f"make_agent: role = {role!r}: allowed roles are ['follower', 'leader']")
    ast = _settings(AgentSettings, agent_settings)
    ast = dataclasses.replace(ast, local_planner=bool(local_planner))
    lp = LocalPlanner(_settings(LocalPlannerSettings, local_planner_settings)) if local_planner else None
    nav = None
    if navigation is not None:
        from controllers.navigation import Navigator

        integ = navigation.get("integrity")
        nav = Navigator(params, make_navigation_settings(navigation.get("settings")),
                        navigation.get("initial", ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))),
                        integrity=None if integ is None else make_navigation_settings(integ))
    return Agent(vessel_id, guidance, ctrl, lp, static_points, ast, navigation=nav, params=params)


def make_settings(name: str, settings: Mapping[str, Any] | None = None):
    """The validated Settings dataclass of a registered controller from a plain mapping."""
    _, scls = lookup(name)
    return _settings(scls, settings)


_GUIDANCE_SETTINGS = {
    "local_planner": ("controllers.guidance.local_planner", "LocalPlannerSettings"),
    "leader": ("controllers.guidance.leader", "LeaderSettings"),
    "follower": ("controllers.guidance.follower", "FollowerSettings"),
    "agent": ("controllers.agent", "AgentSettings"),
}


def make_guidance_settings(kind: str, settings: Mapping[str, Any] | None = None):
    """Validated guidance settings: kind is local_planner, leader, follower or agent."""
    if kind not in _GUIDANCE_SETTINGS:
        raise ValueError(f"unknown guidance settings kind {kind!r}: allowed {sorted(_GUIDANCE_SETTINGS)}")
    mod, cls = _GUIDANCE_SETTINGS[kind]
    return _settings(getattr(importlib.import_module(mod), cls), settings)
