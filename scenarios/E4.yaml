# E4 (Table II): leader PI, followers FLMPC; local planner on followers only.
extends: common/e_fleet.yaml
name: E4
description: "Table II E4: 2 vessels, leader pi, followers flmpc, local planner on followers only"
vessels:
  - {name: leader, controller: {name: pi}, local_planner: false}
  - {name: follower1, controller: {name: flmpc}, local_planner: true}
