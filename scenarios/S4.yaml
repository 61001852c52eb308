# S4 (Table II): leader PI, followers PI; local planner on followers only.
extends: common/s_fleet.yaml
name: S4
description: "Table II S4: 3 vessels, leader pi, followers pi, local planner on followers only"
vessels:
  - {name: leader, controller: {name: pi}, local_planner: false}
  - {name: follower1, controller: {name: pi}, local_planner: true}
  - {name: follower2, controller: {name: pi}, local_planner: true}
