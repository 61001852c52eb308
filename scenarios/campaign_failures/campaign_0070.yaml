# campaign campaign #70: 9 vessels, canal_bridge, two_columns, speed 0.355 m/s, stop, change mirror
# sampled by `testbed campaign` (seed 0, default spec) on f1b0b80; a hull-hull contact there (README in this folder). reproduce: testbed run scenarios/campaign_failures/campaign_0070.yaml
name: campaign_0070
description: 'campaign campaign #70: 9 vessels, canal_bridge, two_columns, speed 0.355 m/s, stop, change mirror'
map:
  name: canal_bridge
route:
  waypoints:
  - - 32.55
    - 0.01
  - - 52.36
    - -0.67
  speed: 0.355
  closed: false
vessels:
- name: leader
  role: leader
  controller:
    name: nmpc
  initial:
    x: 32.55
    y: 0.01
    psi: -0.0343
- name: f1
  role: follower
  controller:
    name: flmpc
  initial:
    x: 29.751
    y: 1.74
    psi: -0.022
  formation:
    headway: 7.78
    offset: 2.0
    changes:
    - t: 58.2
      offset: -2.0
- name: f2
  role: follower
  controller:
    name: flmpc
  initial:
    x: 29.6
    y: -1.477
    psi: -0.0396
  formation:
    headway: 7.78
    offset: -2.0
    changes:
    - t: 58.2
      offset: 2.0
- name: f3
  role: follower
  controller:
    name: flmpc
  initial:
    x: 27.214
    y: 2.57
    psi: -0.092
  formation:
    headway: 15.56
    offset: 2.0
    changes:
    - t: 58.2
      offset: -2.0
- name: f4
  role: follower
  controller:
    name: flmpc
  initial:
    x: 26.737
    y: -2.053
    psi: -0.0238
  formation:
    headway: 15.56
    offset: -2.0
    changes:
    - t: 58.2
      offset: 2.0
- name: f5
  role: follower
  controller:
    name: pi
  initial:
    x: 24.282
    y: 2.096
    psi: -0.0757
  formation:
    headway: 23.34
    offset: 2.0
    changes:
    - t: 58.2
      offset: -2.0
- name: f6
  role: follower
  controller:
    name: nmpc
  initial:
    x: 24.007
    y: -1.836
    psi: -0.1338
  formation:
    headway: 23.34
    offset: -2.0
    changes:
    - t: 58.2
      offset: 2.0
- name: f7
  role: follower
  controller:
    name: flmpc
  initial:
    x: 21.842
    y: 2.02
    psi: -0.0205
  formation:
    headway: 31.12
    offset: 2.0
    changes:
    - t: 58.2
      offset: -2.0
- name: f8
  role: follower
  controller:
    name: nmpc
  initial:
    x: 21.209
    y: -1.707
    psi: -0.0812
  formation:
    headway: 31.12
    offset: -2.0
    changes:
    - t: 58.2
      offset: 2.0
guidance:
  d_safe: 1.5
  point_spacing: 1.0
timing:
  physics_dt: 0.004
  control_period: 0.5
  duration: 117.5
  kpi_warmup: 30.0
seed: 20419252
outputs:
  mcap: true
  plots: false
  video: false
