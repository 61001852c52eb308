# campaign campaign #62: 5 vessels, canal_bridge, two_columns, speed 0.505 m/s, no stop, change mirror
# sampled by `testbed campaign --seed 1` on fe2d654 with plan_consistency 0.5 and priority_error_limit 1.0 (in the file); one hull-hull contact there. reproduce: testbed run scenarios/campaign_failures/campaign_s1_0062.yaml
name: campaign_0062
description: 'campaign campaign #62: 5 vessels, canal_bridge, two_columns, speed 0.505 m/s, no stop, change mirror'
map:
  name: canal_bridge
route:
  waypoints:
  - - 19.0
    - 0.84
  - - 36.16
    - 0.84
  - - 46.16
    - 0.4
  - - 76.19
    - 0.4
  speed: 0.505
  closed: false
vessels:
- name: leader
  role: leader
  controller:
    name: flmpc
  initial:
    x: 19.0
    y: 0.84
    psi: 0.0
- name: f1
  role: follower
  controller:
    name: nmpc
  initial:
    x: 17.051
    y: 2.991
    psi: 0.0504
  formation:
    headway: 4.36
    offset: 2.0
    changes:
    - t: 37.0
      offset: -2.0
- name: f2
  role: follower
  controller:
    name: nmpc
  initial:
    x: 16.737
    y: -0.886
    psi: 0.0232
  formation:
    headway: 4.36
    offset: -2.0
    changes:
    - t: 37.0
      offset: 2.0
- name: f3
  role: follower
  controller:
    name: pi
  initial:
    x: 14.668
    y: 2.96
    psi: 0.0417
  formation:
    headway: 8.71
    offset: 2.0
    changes:
    - t: 37.0
      offset: -2.0
- name: f4
  role: follower
  controller:
    name: pi
  initial:
    x: 14.404
    y: -1.077
    psi: -0.057
  formation:
    headway: 8.71
    offset: -2.0
    changes:
    - t: 37.0
      offset: 2.0
guidance:
  d_safe: 1.5
  point_spacing: 1.0
  local_planner:
    plan_consistency: 0.5
  agent:
    priority_error_limit: 1.0
timing:
  physics_dt: 0.004
  control_period: 0.5
  duration: 79.5
  kpi_warmup: 30.0
seed: 398813094
outputs:
  mcap: true
  plots: false
  video: false
