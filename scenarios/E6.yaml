# E6 (Table II): leader FLMPC, followers FLMPC; local planner on followers only.
extends: common/e_fleet.yaml
name: E6
description: "Table II E6: 2 vessels, leader flmpc, followers flmpc, local planner on followers only"
vessels:
  - {name: leader, controller: {name: flmpc}, local_planner: false}
  - {name: follower1, controller: {name: flmpc}, local_planner: true}
