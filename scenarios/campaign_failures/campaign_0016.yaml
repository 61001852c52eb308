# campaign campaign #16: 9 vessels, canal_bridge, line, speed 0.472 m/s, no stop, change to_two_columns
# sampled by `testbed campaign` (seed 0) on 5ac0fce with plan_consistency 0.5 and priority_error_limit 1.0 (in the file): 60 hull-hull contacts there with the lift of that commit, none with the lift that keeps the extra from the vessels that yield. reproduce: testbed run scenarios/campaign_failures/campaign_0016.yaml
name: campaign_0016
description: 'campaign campaign #16: 9 vessels, canal_bridge, line, speed 0.472 m/s, no stop, change to_two_columns'
map:
  name: canal_bridge
route:
  waypoints:
  - - 56.64
    - -1.0
  - - 77.1
    - -1.0
  - - 87.1
    - -0.24
  - - 124.84
    - -0.24
  speed: 0.472
  closed: false
vessels:
- name: leader
  role: leader
  controller:
    name: flmpc
  initial:
    x: 56.64
    y: -1.0
    psi: 0.0
- name: f1
  role: follower
  controller:
    name: pi
  initial:
    x: 54.27
    y: -0.869
    psi: 0.0613
  formation:
    headway: 4.66
    offset: 0.0
    changes:
    - t: 48.6
      offset: 2.0
      headway: 4.66
- name: f2
  role: follower
  controller:
    name: flmpc
  initial:
    x: 51.9
    y: -0.791
    psi: 0.0929
  formation:
    headway: 9.32
    offset: 0.0
    changes:
    - t: 48.6
      offset: -2.0
      headway: 4.66
- name: f3
  role: follower
  controller:
    name: pi
  initial:
    x: 50.005
    y: -1.469
    psi: -0.0248
  formation:
    headway: 13.98
    offset: 0.0
    changes:
    - t: 48.6
      offset: 2.0
      headway: 9.32
- name: f4
  role: follower
  controller:
    name: pi
  initial:
    x: 48.206
    y: -0.668
    psi: 0.0853
  formation:
    headway: 18.64
    offset: 0.0
    changes:
    - t: 48.6
      offset: -2.0
      headway: 9.32
- name: f5
  role: follower
  controller:
    name: nmpc
  initial:
    x: 45.923
    y: -0.956
    psi: 0.0893
  formation:
    headway: 23.31
    offset: 0.0
    changes:
    - t: 48.6
      offset: 2.0
      headway: 13.98
- name: f6
  role: follower
  controller:
    name: pi
  initial:
    x: 43.601
    y: -1.087
    psi: 0.0477
  formation:
    headway: 27.97
    offset: 0.0
    changes:
    - t: 48.6
      offset: -2.0
      headway: 13.98
- name: f7
  role: follower
  controller:
    name: nmpc
  initial:
    x: 41.7
    y: -1.093
    psi: 0.0253
  formation:
    headway: 32.63
    offset: 0.0
    changes:
    - t: 48.6
      offset: 2.0
      headway: 18.64
- name: f8
  role: follower
  controller:
    name: flmpc
  initial:
    x: 38.844
    y: -1.065
    psi: -0.0312
  formation:
    headway: 37.29
    offset: 0.0
    changes:
    - t: 48.6
      offset: -2.0
      headway: 18.64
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
  duration: 103.0
  kpi_warmup: 30.0
seed: 390520226
outputs:
  mcap: true
  plots: false
  video: false
