# Ten vessels of mixed controllers (NMPC leader; followers NMPC, FL-MPC, PI in turn) in the
# canal, through the 8 m bridge opening in three columns (offsets +2, 0, -2 m; headways 5-30 s),
# to a route that ends in a stop. Each follower starts in its slot at the route speed.
extends: common/canal.yaml
name: fleet10_canal
description: 10 vessels (NMPC/FL-MPC/PI), canal, three columns through the bridge, route ends in a stop
route:
  waypoints:
  - [15, 0]
  - [185, 0]
  speed: 0.4
  closed: false
vessels:
- name: leader
  role: leader
  controller: {name: nmpc}
  initial: {x: 15.0, y: 0.0, psi: 0.0}
- name: f1
  role: follower
  controller: {name: nmpc}
  initial: {x: 13.0, y: 2.0, psi: 0.0}
  formation: {headway: 5, offset: 2}
- name: f2
  role: follower
  controller: {name: flmpc}
  initial: {x: 13.0, y: -2.0, psi: 0.0}
  formation: {headway: 5, offset: -2}
- name: f3
  role: follower
  controller: {name: pi}
  initial: {x: 11.0, y: 0.0, psi: 0.0}
  formation: {headway: 10, offset: 0}
- name: f4
  role: follower
  controller: {name: nmpc}
  initial: {x: 9.0, y: 2.0, psi: 0.0}
  formation: {headway: 15, offset: 2}
- name: f5
  role: follower
  controller: {name: flmpc}
  initial: {x: 9.0, y: -2.0, psi: 0.0}
  formation: {headway: 15, offset: -2}
- name: f6
  role: follower
  controller: {name: pi}
  initial: {x: 7.0, y: 0.0, psi: 0.0}
  formation: {headway: 20, offset: 0}
- name: f7
  role: follower
  controller: {name: nmpc}
  initial: {x: 5.0, y: 2.0, psi: 0.0}
  formation: {headway: 25, offset: 2}
- name: f8
  role: follower
  controller: {name: flmpc}
  initial: {x: 5.0, y: -2.0, psi: 0.0}
  formation: {headway: 25, offset: -2}
- name: f9
  role: follower
  controller: {name: pi}
  initial: {x: 3.0, y: 0.0, psi: 0.0}
  formation: {headway: 30, offset: 0}
