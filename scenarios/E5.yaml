# E5 (Table II): leader NMPC, followers NMPC; local planner on followers only.
extends: common/e_fleet.yaml
name: E5
description: "Table II E5: 2 vessels, leader nmpc, followers nmpc, local planner on followers only"
vessels:
  - {name: leader, controller: {name: nmpc}, local_planner: false}
  - {name: follower1, controller: {name: nmpc}, local_planner: true}
