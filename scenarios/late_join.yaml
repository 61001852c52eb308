# A follower joining late from behind: four vessels sail in formation down the canal
# (NMPC leader at 0.5 m/s; FL-MPC and NMPC at 5 s, +-2 m; PI at 15 s, 0 m); a fifth (NMPC)
# starts at rest 35 m behind the leader and has to catch up to its slot (10 s, +2 m),
# passing the PI follower on the way, before the fleet goes through the bridge opening. The
# route ends in a stop.
extends: common/canal.yaml
name: late_join
description: "5 vessels, canal: one follower joins from 35 m behind, passing another; bridge; stop"
route:
  waypoints: [[40, 0], [190, 0]]
  speed: 0.5          # m/s
  closed: false
timing:
  duration: 340.0     # s
vessels:
  - {name: leader, role: leader, controller: {name: nmpc}, initial: {x: 40.0, y: 0.0}}
  - name: f1
    role: follower
    controller: {name: flmpc}
    initial: {x: 37.5, y: 2.0}
    formation: {headway: 5.0, offset: 2.0}
  - name: f2
    role: follower
    controller: {name: nmpc}
    initial: {x: 37.5, y: -2.0}
    formation: {headway: 5.0, offset: -2.0}
  - name: f3
    role: follower
    controller: {name: pi}
    initial: {x: 32.5, y: 0.0}
    formation: {headway: 15.0, offset: 0.0}
  - name: joiner
    role: follower
    controller: {name: nmpc}
    initial: {x: 5.0, y: 0.0}
    formation: {headway: 10.0, offset: 2.0}
