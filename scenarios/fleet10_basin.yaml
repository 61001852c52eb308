# Ten vessels of mixed controllers on the paper's route in the Marineterrein basin, three
# columns (offsets +2, 0, -2 m; headways 5-30 s), ending in a stop; starting in their slots.
extends: common/basin.yaml
name: fleet10_basin
description: 10 vessels (NMPC/FL-MPC/PI), Marineterrein route, three columns, ends in a stop
route:
  waypoints:
  - [20, 25]
  - [20, 80]
  - [35, 105]
  - [60, 105]
  speed: 0.5
  closed: false
vessels:
- name: leader
  role: leader
  controller: {name: nmpc}
  initial: {x: 20.0, y: 25.0, psi: 1.5707963267948966}
- name: f1
  role: follower
  controller: {name: nmpc}
  initial: {x: 18.0, y: 22.5, psi: 1.5707963267948966}
  formation: {headway: 5, offset: 2}
- name: f2
  role: follower
  controller: {name: flmpc}
  initial: {x: 22.0, y: 22.5, psi: 1.5707963267948966}
  formation: {headway: 5, offset: -2}
- name: f3
  role: follower
  controller: {name: pi}
  initial: {x: 20.0, y: 20.0, psi: 1.5707963267948966}
  formation: {headway: 10, offset: 0}
- name: f4
  role: follower
  controller: {name: nmpc}
  initial: {x: 18.0, y: 17.5, psi: 1.5707963267948966}
  formation: {headway: 15, offset: 2}
- name: f5
  role: follower
  controller: {name: flmpc}
  initial: {x: 22.0, y: 17.5, psi: 1.5707963267948966}
  formation: {headway: 15, offset: -2}
- name: f6
  role: follower
  controller: {name: pi}
  initial: {x: 20.0, y: 15.0, psi: 1.5707963267948966}
  formation: {headway: 20, offset: 0}
- name: f7
  role: follower
  controller: {name: nmpc}
  initial: {x: 18.0, y: 12.5, psi: 1.5707963267948966}
  formation: {headway: 25, offset: 2}
- name: f8
  role: follower
  controller: {name: flmpc}
  initial: {x: 22.0, y: 12.5, psi: 1.5707963267948966}
  formation: {headway: 25, offset: -2}
- name: f9
  role: follower
  controller: {name: pi}
  initial: {x: 20.0, y: 10.0, psi: 1.5707963267948966}
  formation: {headway: 30, offset: 0}
