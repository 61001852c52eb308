"""Building a run's parts from a validated scenario: plant and design parameters per vessel,
and one agent per vessel through the controller registry (the testbed never names a
particular controller)."""

from __future__ import annotations

import numpy as np

from controllers import registry as creg
from controllers.fossen import FossenParams
from testbed.plant.vessel_model import VesselParams
from testbed.scenario.schema import Scenario, design_fossen_params


def vessel_params_for(sc: Scenario) -> tuple[dict[str, VesselParams], dict[str, FossenParams]]:
    """(plant parameters, controllers' design-model parameters) per vessel."""
    plant, design = {}, {}
    for v in sc.vessels:
        base = VesselParams.load(v.model)
        plant[v.name] = base.replace(**v.plant_params)
        design[v.name] = design_fossen_params(v)   # params.yaml, design_model file, design_params
    return plant, design


def build_agents(sc: Scenario, design: dict[str, FossenParams], cmap, navigation: dict | None = None,
                 controllers: dict | None = None) -> dict:
    """One agent per vessel.

    ``navigation``: vessel -> {"settings": EKF settings mapping, "integrity": the integrity
    EKF's or None} for the vessels whose agent estimates its own state from measurements
    (sensors on); the filters start from the scenario's initial state. ``controllers``:
    vessel -> a ready Controller object that replaces the scenario's (FormationEnv's
    learner)."""
    static = cmap.point_masses(sc.guidance.point_spacing)
    lp_settings = {"d_safe_vessel": sc.guidance.d_safe, "d_safe_obstacle": sc.guidance.d_safe,
                   **sc.guidance.local_planner}
    agents = {}
    fleets = sc.fleets()
    navigation = navigation or {}
    controllers = controllers or {}
    for v in sc.vessels:
        kw = {}
        if v.role == "leader":
            route = sc.route_of(v)
            kw["route"] = {"waypoints": np.asarray(route.waypoints, dtype=float),
                           "speed": route.speed, "closed": route.closed}
            kw["leader_settings"] = sc.guidance.leader or None
            kw["fleets"] = fleets
        else:
            kw["leader_id"] = fleets[v.name]
            kw["fleets"] = fleets
            kw["follower_settings"] = {**sc.guidance.follower, "headway": v.formation.headway,
                                       "offset": v.formation.offset}
            if "min_speed" not in sc.guidance.follower:
                # distance headway below the fleet's route speed: the formation keeps the
                # geometry it has at cruise when the leader slows down or stops
                kw["follower_settings"]["min_speed"] = sc.routes()[fleets[v.name]].speed
            # slot_clearance, when the scenario does not set it: d_safe + the local planner's
            # margin (make_agent fills it in from the planner's settings)
        if v.name in navigation:
            i = v.initial
            kw["navigation"] = {**navigation[v.name], "initial": ((i.x, i.y, i.psi), (i.u, i.v, i.r))}
        ctrl = controllers.get(v.name, v.controller.spec())
        agents[v.name] = creg.make_agent(
            v.name, ctrl, design[v.name], v.controller.settings, role=v.role,
            local_planner=v.local_planner, local_planner_settings=lp_settings,
            static_points=static, agent_settings=sc.guidance.agent or None, **kw)
    return agents
