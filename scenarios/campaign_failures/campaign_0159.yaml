# campaign campaign #159: 9 vessels, marineterrein, three_columns, speed 0.344 m/s, stop, change mirror
# sampled by `testbed campaign` (seed 0, default spec) on f1b0b80; a hull-hull contact there (README in this folder). reproduce: testbed run scenarios/campaign_failures/campaign_0159.yaml
name: campaign_0159
description: 'campaign campaign #159: 9 vessels, marineterrein, three_columns, speed 0.344 m/s, stop, change mirror'
map:
  name: marineterrein
route:
  waypoints:
  - - 36.4
    - 80.61
  - - 37.61
    - 92.44
  - - 39.51
    - 110.84
  speed: 0.344
  closed: false
vessels:
- name: leader
  role: leader
  controller:
    name: nmpc
  initial:
    x: 36.4
    y: 80.61
    psi: 1.4686
- name: f1
  role: follower
  controller:
    name: pi
  initial:
    x: 34.344
    y: 79.188
    psi: 1.4596
  formation:
    headway: 3.48
    offset: 2.0
    changes:
    - t: 52.8
      offset: -2.0
- name: f2
  role: follower
  controller:
    name: flmpc
  initial:
    x: 37.918
    y: 79.017
    psi: 1.5289
  formation:
    headway: 3.48
    offset: -2.0
    changes:
    - t: 52.8
      offset: 2.0
- name: f3
  role: follower
  controller:
    name: flmpc
  initial:
    x: 35.9
    y: 78.212
    psi: 1.3751
  formation:
    headway: 6.95
    offset: 0.0
    changes:
    - t: 52.8
      offset: -0.0
- name: f4
  role: follower
  controller:
    name: pi
  initial:
    x: 33.995
    y: 77.154
    psi: 1.5576
  formation:
    headway: 10.43
    offset: 2.0
    changes:
    - t: 52.8
      offset: -2.0
- name: f5
  role: follower
  controller:
    name: flmpc
  initial:
    x: 38.367
    y: 77.13
    psi: 1.4248
  formation:
    headway: 10.43
    offset: -2.0
    changes:
    - t: 52.8
      offset: 2.0
- name: f6
  role: follower
  controller:
    name: flmpc
  initial:
    x: 36.123
    y: 75.612
    psi: 1.5163
  formation:
    headway: 13.91
    offset: 0.0
    changes:
    - t: 52.8
      offset: -0.0
- name: f7
  role: follower
  controller:
    name: nmpc
  initial:
    x: 33.741
    y: 74.761
    psi: 1.4361
  formation:
    headway: 17.39
    offset: 2.0
    changes:
    - t: 52.8
      offset: -2.0
- name: f8
  role: follower
  controller:
    name: nmpc
  initial:
    x: 37.805
    y: 74.581
    psi: 1.4442
  formation:
    headway: 17.39
    offset: -2.0
    changes:
    - t: 52.8
      offset: 2.0
guidance:
  d_safe: 1.5
  point_spacing: 1.0
timing:
  physics_dt: 0.004
  control_period: 0.5
  duration: 115.5
  kpi_warmup: 30.0
seed: 2073504748
outputs:
  mcap: true
  plots: false
  video: false
