# campaign campaign #5: 6 vessels, marineterrein, three_columns, speed 0.464 m/s, stop, change mirror
# sampled by `testbed campaign` (seed 0, default spec) on f1b0b80; a hull-hull contact there (README in this folder). reproduce: testbed run scenarios/campaign_failures/campaign_0005.yaml
name: campaign_0005
description: 'campaign campaign #5: 6 vessels, marineterrein, three_columns, speed 0.464 m/s, stop, change mirror'
map:
  name: marineterrein
route:
  waypoints:
  - - 47.85
    - 52.06
  - - 20.89
    - 57.32
  speed: 0.464
  closed: false
vessels:
- name: leader
  role: leader
  controller:
    name: pi
  initial:
    x: 47.85
    y: 52.06
    psi: 2.9489
- name: f1
  role: follower
  controller:
    name: pi
  initial:
    x: 49.068
    y: 49.748
    psi: 2.8599
  formation:
    headway: 3.49
    offset: 2.0
    changes:
    - t: 41.6
      offset: -2.0
- name: f2
  role: follower
  controller:
    name: pi
  initial:
    x: 49.483
    y: 53.842
    psi: 3.0236
  formation:
    headway: 3.49
    offset: -2.0
    changes:
    - t: 41.6
      offset: 2.0
- name: f3
  role: follower
  controller:
    name: flmpc
  initial:
    x: 50.621
    y: 51.534
    psi: 2.9707
  formation:
    headway: 6.98
    offset: 0.0
    changes:
    - t: 41.6
      offset: -0.0
- name: f4
  role: follower
  controller:
    name: pi
  initial:
    x: 51.815
    y: 49.324
    psi: 2.93
  formation:
    headway: 10.48
    offset: 2.0
    changes:
    - t: 41.6
      offset: -2.0
- name: f5
  role: follower
  controller:
    name: pi
  initial:
    x: 53.324
    y: 53.325
    psi: 2.896
  formation:
    headway: 10.48
    offset: -2.0
    changes:
    - t: 41.6
      offset: 2.0
guidance:
  d_safe: 1.5
  point_spacing: 1.0
timing:
  physics_dt: 0.004
  control_period: 0.5
  duration: 84.5
  kpi_warmup: 30.0
seed: 1314403341
outputs:
  mcap: true
  plots: false
  video: false
