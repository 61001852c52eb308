# campaign campaign #96: 10 vessels, marineterrein, three_columns, speed 0.407 m/s, no stop, change to_line
# sampled by `testbed campaign` (seed 0, default spec) on f1b0b80; a hull-hull contact there (README in this folder). reproduce: testbed run scenarios/campaign_failures/campaign_0096.yaml
name: campaign_0096
description: 'campaign campaign #96: 10 vessels, marineterrein, three_columns, speed 0.407 m/s, no stop, change
  to_line'
map:
  name: marineterrein
route:
  waypoints:
  - - 57.97
    - 38.24
  - - 56.68
    - 49.81
  - - 46.91
    - 57.53
  - - 21.26
    - 69.39
  speed: 0.407
  closed: false
vessels:
- name: leader
  role: leader
  controller:
    name: flmpc
  initial:
    x: 57.97
    y: 38.24
    psi: 1.6816
- name: f1
  role: follower
  controller:
    name: nmpc
  initial:
    x: 56.386
    y: 35.301
    psi: 1.6457
  formation:
    headway: 6.26
    offset: 2.0
    changes:
    - t: 34.6
      offset: 0.0
      headway: 5.41
- name: f2
  role: follower
  controller:
    name: nmpc
  initial:
    x: 60.188
    y: 36.095
    psi: 1.7054
  formation:
    headway: 6.26
    offset: -2.0
    changes:
    - t: 34.6
      offset: 0.0
      headway: 10.81
- name: f3
  role: follower
  controller:
    name: flmpc
  initial:
    x: 58.134
    y: 33.352
    psi: 1.7328
  formation:
    headway: 12.52
    offset: 0.0
    changes:
    - t: 34.6
      offset: 0.0
      headway: 16.22
- name: f4
  role: follower
  controller:
    name: flmpc
  initial:
    x: 56.623
    y: 30.076
    psi: 1.7799
  formation:
    headway: 18.78
    offset: 2.0
    changes:
    - t: 34.6
      offset: 0.0
      headway: 21.62
- name: f5
  role: follower
  controller:
    name: flmpc
  initial:
    x: 60.394
    y: 30.996
    psi: 1.6111
  formation:
    headway: 18.78
    offset: -2.0
    changes:
    - t: 34.6
      offset: 0.0
      headway: 27.03
- name: f6
  role: follower
  controller:
    name: pi
  initial:
    x: 58.805
    y: 28.101
    psi: 1.6919
  formation:
    headway: 25.04
    offset: 0.0
    changes:
    - t: 34.6
      offset: 0.0
      headway: 32.43
- name: f7
  role: follower
  controller:
    name: pi
  initial:
    x: 57.262
    y: 25.373
    psi: 1.7378
  formation:
    headway: 31.29
    offset: 2.0
    changes:
    - t: 34.6
      offset: 0.0
      headway: 37.84
- name: f8
  role: follower
  controller:
    name: pi
  initial:
    x: 60.933
    y: 25.946
    psi: 1.6563
  formation:
    headway: 31.29
    offset: -2.0
    changes:
    - t: 34.6
      offset: 0.0
      headway: 43.24
- name: f9
  role: follower
  controller:
    name: nmpc
  initial:
    x: 59.353
    y: 23.268
    psi: 1.7365
  formation:
    headway: 37.55
    offset: 0.0
    changes:
    - t: 34.6
      offset: 0.0
      headway: 48.65
guidance:
  d_safe: 1.5
  point_spacing: 1.0
timing:
  physics_dt: 0.004
  control_period: 0.5
  duration: 89.5
  kpi_warmup: 30.0
seed: 548388401
outputs:
  mcap: true
  plots: false
  video: false
