# campaign campaign #146: 7 vessels, marineterrein, three_columns, speed 0.591 m/s, stop, change mirror
# sampled by `testbed campaign` (seed 0, default spec) on f1b0b80; a hull-hull contact there (README in this folder). reproduce: testbed run scenarios/campaign_failures/campaign_0146.yaml
name: campaign_0146
description: 'campaign campaign #146: 7 vessels, marineterrein, three_columns, speed 0.591 m/s, stop, change mirror'
map:
  name: marineterrein
route:
  waypoints:
  - - 53.5
    - 80.72
  - - 54.09
    - 92.67
  - - 48.39
    - 108.34
  - - 32.3
    - 111.75
  speed: 0.591
  closed: false
vessels:
- name: leader
  role: leader
  controller:
    name: flmpc
  initial:
    x: 53.5
    y: 80.72
    psi: 1.5211
- name: f1
  role: follower
  controller:
    name: pi
  initial:
    x: 51.664
    y: 76.002
    psi: 1.5014
  formation:
    headway: 7.73
    offset: 2.0
    changes:
    - t: 41.1
      offset: -2.0
- name: f2
  role: follower
  controller:
    name: pi
  initial:
    x: 54.852
    y: 76.18
    psi: 1.5101
  formation:
    headway: 7.73
    offset: -2.0
    changes:
    - t: 41.1
      offset: 2.0
- name: f3
  role: follower
  controller:
    name: nmpc
  initial:
    x: 52.998
    y: 71.82
    psi: 1.4386
  formation:
    headway: 15.47
    offset: 0.0
    changes:
    - t: 41.1
      offset: -0.0
- name: f4
  role: follower
  controller:
    name: nmpc
  initial:
    x: 50.821
    y: 67.138
    psi: 1.5121
  formation:
    headway: 23.2
    offset: 2.0
    changes:
    - t: 41.1
      offset: -2.0
- name: f5
  role: follower
  controller:
    name: nmpc
  initial:
    x: 54.795
    y: 66.742
    psi: 1.5178
  formation:
    headway: 23.2
    offset: -2.0
    changes:
    - t: 41.1
      offset: 2.0
- name: f6
  role: follower
  controller:
    name: pi
  initial:
    x: 52.617
    y: 61.985
    psi: 1.5236
  formation:
    headway: 30.94
    offset: 0.0
    changes:
    - t: 41.1
      offset: -0.0
guidance:
  d_safe: 1.5
  point_spacing: 1.0
timing:
  physics_dt: 0.004
  control_period: 0.5
  duration: 108.0
  kpi_warmup: 30.0
seed: 345736024
outputs:
  mcap: true
  plots: false
  video: false
