# E2 (Table II): leader NMPC, followers NMPC; local planner on all vessels.
extends: common/e_fleet.yaml
name: E2
description: "Table II E2: 2 vessels, leader nmpc, followers nmpc, local planner on all vessels"
vessels:
  - {name: leader, controller: {name: nmpc}, local_planner: true}
  - {name: follower1, controller: {name: nmpc}, local_planner: true}
