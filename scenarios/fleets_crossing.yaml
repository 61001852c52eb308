# Two fleets crossing (a route per leader): fleet "alpha" (NMPC leader, followers NMPC and
# FL-MPC at 5 s, +-2 m) sails east along x = 30 m; fleet "bravo" (NMPC leader, followers PI
# and NMPC at 5 s, +-2 m) sails south along y = 70 m. The leaders reach the crossing point
# (30, 70) at about the same time (t ~ 120 s). Fleet priority by leader name: bravo's
# followers keep their slots clear of alpha's vessels (guidance.follower), every vessel's
# local planner keeps d_safe from every other. Both routes end in a stop.
extends: common/basin.yaml
name: fleets_crossing
description: "Two fleets of 3 crossing at right angles in the basin (a route per leader), routes end in a stop"
timing:
  duration: 240.0     # s
vessels:
  - name: alpha
    role: leader
    controller: {name: nmpc}
    initial: {x: 30.0, y: 10.0, psi: 1.5707963267948966}
    route: {waypoints: [[30, 10], [30, 110]], speed: 0.5, closed: false}
  - name: alpha_f1
    role: follower
    leader: alpha
    controller: {name: nmpc}
    initial: {x: 28.0, y: 7.5, psi: 1.5707963267948966}
    formation: {headway: 5.0, offset: 2.0}
  - name: alpha_f2
    role: follower
    leader: alpha
    controller: {name: flmpc}
    initial: {x: 32.0, y: 7.5, psi: 1.5707963267948966}
    formation: {headway: 5.0, offset: -2.0}
  - name: bravo
    role: leader
    controller: {name: nmpc}
    initial: {x: 78.0, y: 70.0, psi: 3.141592653589793}
    route: {waypoints: [[78, 70], [12, 70]], speed: 0.4, closed: false}
  - name: bravo_f1
    role: follower
    leader: bravo
    controller: {name: pi}
    initial: {x: 80.0, y: 68.0, psi: 3.141592653589793}
    formation: {headway: 5.0, offset: 2.0}
  - name: bravo_f2
    role: follower
    leader: bravo
    controller: {name: nmpc}
    initial: {x: 80.0, y: 72.0, psi: 3.141592653589793}
    formation: {headway: 5.0, offset: -2.0}
