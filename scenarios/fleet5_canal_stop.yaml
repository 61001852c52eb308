# Five vessels of mixed controllers in the canal, through the bridge opening, to a route
# that ends in a stop (the case of issue 18): an NMPC leader on a straight 160 m route at
# 0.4 m/s; followers NMPC (5 s, +2 m), FL-MPC (5 s, -2 m), PI (10 s, 0 m) and NMPC
# (15 s, 0 m), each starting in its slot at 0.4 m/s. Nominal plant, local planner on all.
# With the paper's eq. (14)-(16) (guidance.follower.spacing=time) the slots converge on the
# stopped leader; with the safe extension they keep their distance.
extends: common/canal.yaml
name: fleet5_canal_stop
description: "5 vessels (NMPC/FL-MPC/PI), canal, through the bridge, route ends in a stop"
route:
  waypoints: [[20, 0], [180, 0]]
  speed: 0.4          # m/s
  closed: false
vessels:
  - {name: leader, role: leader, controller: {name: nmpc}, initial: {x: 20.0, y: 0.0}}
  - name: f_nmpc
    role: follower
    controller: {name: nmpc}
    initial: {x: 18.0, y: 2.0}
    formation: {headway: 5.0, offset: 2.0}
  - name: f_flmpc
    role: follower
    controller: {name: flmpc}
    initial: {x: 18.0, y: -2.0}
    formation: {headway: 5.0, offset: -2.0}
  - name: f_pi
    role: follower
    controller: {name: pi}
    initial: {x: 16.0, y: 0.0}
    formation: {headway: 10.0, offset: 0.0}
  - name: f_nmpc2
    role: follower
    controller: {name: nmpc}
    initial: {x: 14.0, y: 0.0}
    formation: {headway: 15.0, offset: 0.0}
