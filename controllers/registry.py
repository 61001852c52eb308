"""Controller registry: name -> (class, settings class), imported lazily; agent factory."""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any, Mapping

from controllers.fossen import FossenParams

_CONTROLLERS = {
    "pi": ("controllers.pi", "PIController", "PISettings"),
    "nmpc": ("controllers.nmpc", "NMPC", "NMPCSettings"),
    "flmpc": ("controllers.flmpc", "FLMPC", "FLMPCSettings"),
}


def controller_names() -> list[str]:
    return sorted(_CONTROLLERS)


def lookup(name: str):
    """(controller class, settings class) for a registered name (imported on first use)."""
    if name not in _CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}: allowed names are {controller_names()}")
    mod_name, cls_name, set_name = _CONTROLLERS[name]
    mod = importlib.import_module(mod_name)
    return getattr(mod, cls_name), getattr(mod, set_name)


def _settings(cls, settings):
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
    """Build a controller by name with settings from a plain mapping (e.g. YAML)."""
    cls, scls = lookup(name)
    return cls(params, _settings(scls, settings))


def make_agent(vessel_id: str, controller: str | Any, params: FossenParams,
               controller_settings: Mapping[str, Any] | None = None, *, role: str = "leader",
               route=None, leader_id: str | None = None, leader_settings=None,
               follower_settings=None, local_planner: bool = True, local_planner_settings=None,
               static_points=None, agent_settings=None):
    """Convenience factory for an ``Agent``.

    role "leader" needs ``route`` (a ``Route``, or a mapping {waypoints, speed, closed});
    role "follower" needs ``leader_id``. ``controller`` is a registered name or a ready
    Controller object. Settings may be dataclass instances or plain mappings.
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
        guidance = LeaderPlanner(route, _settings(LeaderSettings, leader_settings))
    elif role == "follower":
        if not leader_id:
            raise ValueError("make_agent: role 'follower' needs leader_id")
        guidance = FollowerPlanner(leader_id, _settings(FollowerSettings, follower_settings))
    else:
        raise ValueError(f"make_agent: role = {role!r}: allowed roles are ['follower', 'leader']")
    ast = _settings(AgentSettings, agent_settings)
    ast = dataclasses.replace(ast, local_planner=bool(local_planner))
    lp = LocalPlanner(_settings(LocalPlannerSettings, local_planner_settings)) if local_planner else None
    return Agent(vessel_id, guidance, ctrl, lp, static_points, ast)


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
