# Five vessels of mixed controllers on the paper's route in the Marineterrein basin (east, a
# turn to the north-east, north), ending in a stop: NMPC leader; followers FL-MPC (5 s, +2 m),
# PI (5 s, -2 m), NMPC (10 s, 0 m), FL-MPC (15 s, 0 m), starting in their slots.
extends: common/basin.yaml
name: fleet5_basin
description: 5 vessels (NMPC/FL-MPC/PI), Marineterrein route with turns, ends in a stop
route:
  waypoints:
  - [20, 10]
  - [20, 80]
  - [35, 105]
  - [60, 105]
  speed: 0.5
  closed: false
vessels:
- name: leader
  role: leader
  controller: {name: nmpc}
  initial: {x: 20.0, y: 10.0, psi: 1.5707963267948966}
- name: f1
  role: follower
  controller: {name: flmpc}
  initial: {x: 18.0, y: 7.5, psi: 1.5707963267948966}
  formation: {headway: 5, offset: 2}
- name: f2
  role: follower
  controller: {name: pi}
  initial: {x: 22.0, y: 7.5, psi: 1.5707963267948966}
  formation: {headway: 5, offset: -2}
- name: f3
  role: follower
  controller: {name: nmpc}
  initial: {x: 20.0, y: 5.0, psi: 1.5707963267948966}
  formation: {headway: 10, offset: 0}
- name: f4
  role: follower
  controller: {name: flmpc}
  initial: {x: 20.0, y: 2.5, psi: 1.5707963267948966}
  formation: {headway: 15, offset: 0}
