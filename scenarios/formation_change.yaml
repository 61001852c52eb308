# Dynamic formations (the paper did not test them): five vessels on the paper's route in the
# Marineterrein basin, starting in line astern (headways 5, 10, 15, 20 s, offset 0). At
# t = 80 s the fleet changes to an echelon to starboard (offsets +2, +4, +6, +8 m); at
# t = 170 s neighbouring followers swap their offsets (f1 <-> f2, f3 <-> f4), so their slots
# cross. The changes are rate-limited (guidance.follower.offset_rate).
extends: common/basin.yaml
name: formation_change
description: "5 vessels: line astern -> echelon (80 s) -> offsets swapped (170 s), route ends in a stop"
route:
  waypoints: [[20, 15], [20, 80], [35, 105], [60, 105]]
  speed: 0.5          # m/s
  closed: false
vessels:
  - {name: leader, role: leader, controller: {name: nmpc}, initial: {x: 20.0, y: 15.0, psi: 1.5707963267948966}}
  - name: f1
    role: follower
    controller: {name: nmpc}
    initial: {x: 20.0, y: 12.5, psi: 1.5707963267948966}
    formation:
      headway: 5.0
      offset: 0.0
      changes: [{t: 80.0, offset: 2.0}, {t: 170.0, offset: 4.0}]
  - name: f2
    role: follower
    controller: {name: flmpc}
    initial: {x: 20.0, y: 10.0, psi: 1.5707963267948966}
    formation:
      headway: 10.0
      offset: 0.0
      changes: [{t: 80.0, offset: 4.0}, {t: 170.0, offset: 2.0}]
  - name: f3
    role: follower
    controller: {name: pi}
    initial: {x: 20.0, y: 7.5, psi: 1.5707963267948966}
    formation:
      headway: 15.0
      offset: 0.0
      changes: [{t: 80.0, offset: 6.0}, {t: 170.0, offset: 8.0}]
  - name: f4
    role: follower
    controller: {name: nmpc}
    initial: {x: 20.0, y: 5.0, psi: 1.5707963267948966}
    formation:
      headway: 20.0
      offset: 0.0
      changes: [{t: 80.0, offset: 8.0}, {t: 170.0, offset: 6.0}]
