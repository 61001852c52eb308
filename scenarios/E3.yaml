# E3 (Table II): leader FLMPC, followers FLMPC; local planner on all vessels.
extends: common/e_fleet.yaml
name: E3
description: "Table II E3: 2 vessels, leader flmpc, followers flmpc, local planner on all vessels"
vessels:
  - {name: leader, controller: {name: flmpc}, local_planner: true}
  - {name: follower1, controller: {name: flmpc}, local_planner: true}
