# S6 (Table II): leader FLMPC, followers FLMPC; local planner on followers only.
extends: common/s_fleet.yaml
name: S6
description: "Table II S6: 3 vessels, leader flmpc, followers flmpc, local planner on followers only"
vessels:
  - {name: leader, controller: {name: flmpc}, local_planner: false}
  - {name: follower1, controller: {name: flmpc}, local_planner: true}
  - {name: follower2, controller: {name: flmpc}, local_planner: true}
