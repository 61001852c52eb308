# campaign campaign #90: 6 vessels, canal_bridge, two_columns, speed 0.402 m/s, no stop, change to_line
# sampled by `testbed campaign` (seed 0, default spec) on f1b0b80; a hull-hull contact there (README in this folder). reproduce: testbed run scenarios/campaign_failures/campaign_0090.yaml
name: campaign_0090
description: 'campaign campaign #90: 6 vessels, canal_bridge, two_columns, speed 0.402 m/s, no stop, change to_line'
map:
  name: canal_bridge
route:
  waypoints:
  - - 16.05
    - -0.34
  - - 59.2
    - -0.34
  speed: 0.402
  closed: false
vessels:
- name: leader
  role: leader
  controller:
    name: flmpc
  initial:
    x: 16.05
    y: -0.34
    psi: 0.0
- name: f1
  role: follower
  controller:
    name: pi
  initial:
    x: 13.734
    y: 1.631
    psi: -0.0788
  formation:
    headway: 5.47
    offset: 2.0
    changes:
    - t: 22.0
      offset: 0.0
      headway: 5.47
- name: f2
  role: follower
  controller:
    name: nmpc
  initial:
    x: 13.74
    y: -2.468
    psi: 0.0422
  formation:
    headway: 5.47
    offset: -2.0
    changes:
    - t: 22.0
      offset: 0.0
      headway: 10.95
- name: f3
  role: follower
  controller:
    name: flmpc
  initial:
    x: 11.251
    y: 1.384
    psi: 0.049
  formation:
    headway: 10.95
    offset: 2.0
    changes:
    - t: 22.0
      offset: 0.0
      headway: 16.42
- name: f4
  role: follower
  controller:
    name: pi
  initial:
    x: 11.906
    y: -2.651
    psi: 0.0372
  formation:
    headway: 10.95
    offset: -2.0
    changes:
    - t: 22.0
      offset: 0.0
      headway: 21.89
- name: f5
  role: follower
  controller:
    name: pi
  initial:
    x: 9.548
    y: 1.646
    psi: -0.0448
  formation:
    headway: 16.42
    offset: 2.0
    changes:
    - t: 22.0
      offset: 0.0
      headway: 27.36
guidance:
  d_safe: 1.5
  point_spacing: 1.0
timing:
  physics_dt: 0.004
  control_period: 0.5
  duration: 73.0
  kpi_warmup: 30.0
seed: 388244590
outputs:
  mcap: true
  plots: false
  video: false
