# Tuning scenario T1: nominal plant, 3 vessels, local planner on all vessels, one moored
# object on follower1's track. The Marineterrein basin sailed the other way from S1-S6:
# westward along the north side, then south-west and south (two turns within 150 s).
extends: common/tuning.yaml
name: T1_basin
description: "Tuning: nominal plant, 3 vessels, local planner on all, basin westward route, one object"
map:
  name: marineterrein
  obstacles:
    - name: moored_dinghy
      circle: {center: [57.0, 88.0], radius: 0.6}   # m, on follower1's track (+2 m, north)
route:
  waypoints: [[55, 110], [55, 70], [40, 50], [40, 25]]
  speed: 0.5          # m/s
  closed: false
seed: 11
vessels:
  - {name: leader, role: leader, initial: {x: 55.0, y: 110.0, psi: -1.5707963267948966},
     controller: {name: pi}, local_planner: true}
  - {name: follower1, role: follower, initial: {x: 57.0, y: 112.5, psi: -1.5707963267948966},
     formation: {headway: 5.0, offset: 2.0}, controller: {name: pi}, local_planner: true}
  - {name: follower2, role: follower, initial: {x: 53.0, y: 112.5, psi: -1.5707963267948966},
     formation: {headway: 5.0, offset: -2.0}, controller: {name: pi}, local_planner: true}
