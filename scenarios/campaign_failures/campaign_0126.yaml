# campaign campaign #126: 9 vessels, canal_bridge, two_columns, speed 0.334 m/s, no stop, change mirror
# sampled by `testbed campaign` (seed 0, default spec) on c547495 with plan_consistency 0.5 (in the file); one hull-hull contact there (README in this folder). reproduce: testbed run scenarios/campaign_failures/campaign_0126.yaml
name: campaign_0126
description: 'campaign campaign #126: 9 vessels, canal_bridge, two_columns, speed 0.334 m/s, no stop, change mirror'
map:
  name: canal_bridge
route:
  waypoints:
  - - 40.72
    - 0.15
  - - 51.73
    - 0.15
  - - 61.73
    - -0.38
  - - 77.42
    - -0.38
  speed: 0.334
  closed: false
vessels:
- name: leader
  role: leader
  controller:
    name: nmpc
  initial:
    x: 40.72
    y: 0.15
    psi: 0.0
- name: f1
  role: follower
  controller:
    name: pi
  initial:
    x: 38.685
    y: 2.323
    psi: 0.0117
  formation:
    headway: 6.59
    offset: 2.0
    changes:
    - t: 29.8
      offset: -2.0
- name: f2
  role: follower
  controller:
    name: pi
  initial:
    x: 38.235
    y: -1.669
    psi: 0.0597
  formation:
    headway: 6.59
    offset: -2.0
    changes:
    - t: 29.8
      offset: 2.0
- name: f3
  role: follower
  controller:
    name: pi
  initial:
    x: 35.954
    y: 2.26
    psi: -0.0279
  formation:
    headway: 13.17
    offset: 2.0
    changes:
    - t: 29.8
      offset: -2.0
- name: f4
  role: follower
  controller:
    name: pi
  initial:
    x: 36.339
    y: -1.608
    psi: 0.0229
  formation:
    headway: 13.17
    offset: -2.0
    changes:
    - t: 29.8
      offset: 2.0
- name: f5
  role: follower
  controller:
    name: nmpc
  initial:
    x: 33.721
    y: 2.405
    psi: 0.0177
  formation:
    headway: 19.76
    offset: 2.0
    changes:
    - t: 29.8
      offset: -2.0
- name: f6
  role: follower
  controller:
    name: flmpc
  initial:
    x: 34.471
    y: -1.83
    psi: -0.0862
  formation:
    headway: 19.76
    offset: -2.0
    changes:
    - t: 29.8
      offset: 2.0
- name: f7
  role: follower
  controller:
    name: pi
  initial:
    x: 31.889
    y: 1.812
    psi: 0.0678
  formation:
    headway: 26.35
    offset: 2.0
    changes:
    - t: 29.8
      offset: -2.0
- name: f8
  role: follower
  controller:
    name: nmpc
  initial:
    x: 32.121
    y: -2.162
    psi: 0.0329
  formation:
    headway: 26.35
    offset: -2.0
    changes:
    - t: 29.8
      offset: 2.0
guidance:
  d_safe: 1.5
  point_spacing: 1.0
  local_planner:
    plan_consistency: 0.5
timing:
  physics_dt: 0.004
  control_period: 0.5
  duration: 73.0
  kpi_warmup: 30.0
seed: 1697229349
outputs:
  mcap: true
  plots: false
  video: false
