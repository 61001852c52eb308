# S1 (Table II): leader PI, followers PI; local planner on all vessels.
extends: common/s_fleet.yaml
name: S1
description: "Table II S1: 3 vessels, leader pi, followers pi, local planner on all vessels"
vessels:
  - {name: leader, controller: {name: pi}, local_planner: true}
  - {name: follower1, controller: {name: pi}, local_planner: true}
  - {name: follower2, controller: {name: pi}, local_planner: true}
