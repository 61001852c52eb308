# S5 (Table II): leader NMPC, followers NMPC; local planner on followers only.
extends: common/s_fleet.yaml
name: S5
description: "Table II S5: 3 vessels, leader nmpc, followers nmpc, local planner on followers only"
vessels:
  - {name: leader, controller: {name: nmpc}, local_planner: false}
  - {name: follower1, controller: {name: nmpc}, local_planner: true}
  - {name: follower2, controller: {name: nmpc}, local_planner: true}
