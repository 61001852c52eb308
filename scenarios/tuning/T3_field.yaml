# Tuning scenario T3: the `field` plant (wind with gusts, current, RTK-GNSS/compass/gyro
# through each agent's EKF, thruster lag), 2 vessels, local planner on both. The basin's
# west part: north, a turn to the north-east, north-east again (not the E tests' route).
extends: common/tuning.yaml
name: T3_field
description: "Tuning: field plant, 2 vessels, local planner on both, basin west route"
plant:
  fidelity: field
map:
  name: marineterrein
route:
  waypoints: [[15, 30], [40, 30], [55, 50], [60, 95]]
  speed: 0.5          # m/s
  closed: false
seed: 13
vessels:
  - {name: leader, role: leader, initial: {x: 15.0, y: 30.0, psi: 0.0},
     controller: {name: pi}, local_planner: true}
  - {name: follower1, role: follower, initial: {x: 12.5, y: 32.0, psi: 0.0},
     formation: {headway: 5.0, offset: 2.0}, controller: {name: pi}, local_planner: true}
