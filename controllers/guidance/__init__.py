"""Guidance layer: leader and follower global planners (method.md 2a, 2c) and the MILP local
planner (2b)."""

from controllers.guidance.follower import FollowerPlanner, FollowerSettings
from controllers.guidance.leader import LeaderPlanner, LeaderSettings, Route
from controllers.guidance.local_planner import (LocalPlan, LocalPlanner, LocalPlannerSettings,
                                                point_masses, points_from_polygon,
                                                points_from_polyline)

__all__ = ["FollowerPlanner", "FollowerSettings", "LeaderPlanner", "LeaderSettings", "Route",
           "LocalPlan", "LocalPlanner", "LocalPlannerSettings", "point_masses",
           "points_from_polygon", "points_from_polyline"]
