# S3 (Table II): leader FLMPC, followers FLMPC; local planner on all vessels.
extends: common/s_fleet.yaml
name: S3
description: "Table II S3: 3 vessels, leader flmpc, followers flmpc, local planner on all vessels"
vessels:
  - {name: leader, controller: {name: flmpc}, local_planner: true}
  - {name: follower1, controller: {name: flmpc}, local_planner: true}
  - {name: follower2, controller: {name: flmpc}, local_planner: true}
