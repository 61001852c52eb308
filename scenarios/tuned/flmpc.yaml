# Tuned settings of flmpc: written by `testbed tune flmpc`; do not edit by
# hand (rerun the tune). `testbed run --tuned` and `testbed reproduce` apply `settings` to every
# vessel sailing flmpc; `draws` are the scores of every feasible candidate.
controller: flmpc
settings:
  a_diag: [0.4609, 0.4609, 0.4609]
  beta: 2.221
  velocity_reference: correction
  q_diag: [1.0, 1.0, 1.085]
  zeta_weight: 2.442
  allocation:
    wd_diag: [0.1199, 0.1199, 0.1199, 0.1199]
    wrench_weight: [219.6, 219.6, 878.4]
lag_aware: true
provenance:
  tool: testbed tune (testbed/studies/tune.py)
  command: testbed tune flmpc --workers 1 --out out/tune
  method: hand-set defaults + scrambled Latin hypercube (scipy.stats.qmc, seed 0) for 50% of the candidates, then
    a (1+4) evolution strategy in the unit cube (sigma0 0.2, x1.5 / x0.6)
  budget_runs: 120
  runs_per_candidate: 3
  candidates: 40
  feasible_candidates: 27
  scenarios: [T1_basin.yaml, T2_canal.yaml, T3_field.yaml]
  seeds: each scenario's own
  overrides: []
  objective: mean of KPI / max(reference, floor) over every (scenario, seed, vessel, KPI eq. 33-37), reference =
    hand-set pi on the same scenario and seed, floor = 0.1 x the reference KPI's median
  constraints: status ok, min_separation >= d_safe, no vessel/wall/obstacle contact in every run
  best:
    label: c032
    J: 0.9585791362951372
    J_nominal: 0.9081194568473779
    J_field: 1.1099581746384155
    feasible: true
    values: {velocity_reference: correction, beta: 2.221, a: 0.4609, q_r: 1.085, zeta_weight: 2.442, wd: 0.1199,
      wrench_scale: 5.49}
  hand_set: {J: 3.3084113047473096, J_nominal: 2.6600785154482263, J_field: 5.253409672644561, feasible: true}
  date: '2026-12-16T17:51:50+00:00'
  code_version: [3b8c75ac07f8e0e05ad9f44af01db373b03ab926+src.ab58a880bd76]
  wall_time_s: 1334.3
  workers: 1
  spec: tune.yaml
draws:
- {label: c032, J: 0.95858, J_nominal: 0.90812, J_field: 1.10996}
- {label: c027, J: 1.07991, J_nominal: 1.02407, J_field: 1.24744}
- {label: c034, J: 1.13109, J_nominal: 1.03374, J_field: 1.42314}
- {label: c006, J: 1.14126, J_nominal: 1.05029, J_field: 1.41417}
- {label: c033, J: 1.27259, J_nominal: 1.30489, J_field: 1.17566}
- {label: c028, J: 1.2757, J_nominal: 1.07031, J_field: 1.89188}
- {label: c012, J: 1.74375, J_nominal: 1.56771, J_field: 2.27187}
- {label: c016, J: 1.7815, J_nominal: 1.37278, J_field: 3.00765}
- {label: c037, J: 1.83739, J_nominal: 1.65748, J_field: 2.37711}
- {label: c036, J: 2.05293, J_nominal: 2.31882, J_field: 1.25528}
- {label: c003, J: 2.48213, J_nominal: 2.87754, J_field: 1.29591}
- {label: c000, J: 3.30841, J_nominal: 2.66008, J_field: 5.25341}
- {label: c029, J: 3.5233, J_nominal: 0.98467, J_field: 11.13921}
- {label: c038, J: 4.30792, J_nominal: 1.37188, J_field: 13.11603}
- {label: c014, J: 4.94244, J_nominal: 5.92558, J_field: 1.99303}
- {label: c039, J: 5.01922, J_nominal: 1.30669, J_field: 16.15682}
- {label: c002, J: 5.21706, J_nominal: 2.28479, J_field: 14.01387}
- {label: c019, J: 6.84902, J_nominal: 7.71427, J_field: 4.25326}
- {label: c010, J: 12.5456, J_nominal: 15.21932, J_field: 4.52447}
- {label: c015, J: 13.20532, J_nominal: 13.10156, J_field: 13.51659}
- {label: c008, J: 20.50771, J_nominal: 25.54538, J_field: 5.39468}
- {label: c018, J: 25.66621, J_nominal: 30.84372, J_field: 10.13371}
- {label: c005, J: 30.15807, J_nominal: 31.25082, J_field: 26.8798}
- {label: c007, J: 37.82242, J_nominal: 44.54651, J_field: 17.65015}
- {label: c021, J: 40.78437, J_nominal: 47.60678, J_field: 20.31714}
- {label: c017, J: 41.82991, J_nominal: 48.74168, J_field: 21.0946}
- {label: c013, J: 53.96805, J_nominal: 47.93947, J_field: 72.05377}
