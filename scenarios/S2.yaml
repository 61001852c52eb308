# S2 (Table II): leader NMPC, followers NMPC; local planner on all vessels.
extends: common/s_fleet.yaml
name: S2
description: "Table II S2: 3 vessels, leader nmpc, followers nmpc, local planner on all vessels"
vessels:
  - {name: leader, controller: {name: nmpc}, local_planner: true}
  - {name: follower1, controller: {name: nmpc}, local_planner: true}
  - {name: follower2, controller: {name: nmpc}, local_planner: true}
