# Tuning scenario T2: nominal plant, 3 vessels, local planner on the followers only, the
# straight canal with a bridge (opening 8 m at x = 100 m): a lane change before the bridge,
# through the opening in formation (followers at +-2 m), a lane change after it.
extends: common/tuning.yaml
name: T2_canal
description: "Tuning: nominal plant, 3 vessels, local planner on the followers, canal with a bridge"
map:
  name: canal_bridge
route:
  waypoints: [[55, 2.5], [70, 2.5], [85, 0], [120, 0], [135, -2.5], [200, -2.5]]
  speed: 0.5          # m/s
  closed: false
seed: 12
vessels:
  - {name: leader, role: leader, initial: {x: 55.0, y: 2.5, psi: 0.0},
     controller: {name: pi}, local_planner: false}
  - {name: follower1, role: follower, initial: {x: 52.5, y: 4.5, psi: 0.0},
     formation: {headway: 5.0, offset: 2.0}, controller: {name: pi}, local_planner: true}
  - {name: follower2, role: follower, initial: {x: 52.5, y: 0.5, psi: 0.0},
     formation: {headway: 5.0, offset: -2.0}, controller: {name: pi}, local_planner: true}
