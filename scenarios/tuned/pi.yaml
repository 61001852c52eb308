# Tuned settings of pi: written by `testbed tune pi`; do not edit by
# hand (rerun the tune). `testbed run --tuned` and `testbed reproduce` apply `settings` to every
# vessel sailing pi; `draws` are the scores of every feasible candidate.
controller: pi
settings:
  k_pos: [0.4966, 0.4966, 1.017]
  kp: [16.12, 26.88, 3.225]
  ki: [4.672, 7.008, 1.168]
  allocation:
    wd_diag: [5.044, 5.044, 5.044, 5.044]
    wrench_weight: [46.12, 46.12, 184.5]
lag_aware: true
provenance:
  tool: testbed tune (testbed/studies/tune.py)
  command: testbed tune pi --workers 1 --out out/tune
  method: hand-set defaults + scrambled Latin hypercube (scipy.stats.qmc, seed 0) for 50% of the candidates, then
    a (1+4) evolution strategy in the unit cube (sigma0 0.2, x1.5 / x0.6)
  budget_runs: 120
  runs_per_candidate: 3
  candidates: 40
  feasible_candidates: 26
  scenarios: [T1_basin.yaml, T2_canal.yaml, T3_field.yaml]
  seeds: each scenario's own
  overrides: []
  objective: mean of KPI / max(reference, floor) over every (scenario, seed, vessel, KPI eq. 33-37), reference =
    hand-set pi on the same scenario and seed, floor = 0.1 x the reference KPI's median
  constraints: status ok, min_separation >= d_safe, no vessel/wall/obstacle contact in every run
  best:
    label: c038
    J: 0.975736623335901
    J_nominal: 0.9731563004718568
    J_field: 0.9834775919280335
    feasible: true
    values: {k_pos_xy: 0.4966, k_pos_psi: 1.017, kp_scale: 1.075, ki_scale: 1.168, wd: 5.044, wrench_scale: 1.153}
  hand_set: {J: 0.9814711147235707, J_nominal: 0.9752948196314278, J_field: 1.0, feasible: true}
  date: '2026-12-16T17:00:41+00:00'
  code_version: [3b8c75ac07f8e0e05ad9f44af01db373b03ab926+src.ab58a880bd76]
  wall_time_s: 1571.4
  workers: 1
  spec: tune.yaml
draws:
- {label: c038, J: 0.97574, J_nominal: 0.97316, J_field: 0.98348}
- {label: c000, J: 0.98147, J_nominal: 0.97529, J_field: 1.0}
- {label: c029, J: 0.98436, J_nominal: 0.97601, J_field: 1.0094}
- {label: c028, J: 0.98768, J_nominal: 0.99488, J_field: 0.96609}
- {label: c031, J: 0.98949, J_nominal: 0.98088, J_field: 1.01532}
- {label: c027, J: 0.99998, J_nominal: 0.95875, J_field: 1.12368}
- {label: c034, J: 1.0033, J_nominal: 1.01086, J_field: 0.98064}
- {label: c032, J: 1.02065, J_nominal: 1.03526, J_field: 0.97685}
- {label: c033, J: 1.0249, J_nominal: 1.04329, J_field: 0.96972}
- {label: c037, J: 1.03432, J_nominal: 1.04851, J_field: 0.99174}
- {label: c039, J: 1.03763, J_nominal: 1.05991, J_field: 0.9708}
- {label: c036, J: 1.12407, J_nominal: 1.16936, J_field: 0.98821}
- {label: c035, J: 1.16517, J_nominal: 1.22781, J_field: 0.97725}
- {label: c022, J: 1.17492, J_nominal: 0.99984, J_field: 1.70017}
- {label: c005, J: 1.20379, J_nominal: 0.99397, J_field: 1.83327}
- {label: c025, J: 1.23314, J_nominal: 1.25221, J_field: 1.17591}
- {label: c011, J: 1.27438, J_nominal: 1.26374, J_field: 1.30632}
- {label: c030, J: 1.32948, J_nominal: 1.41799, J_field: 1.06394}
- {label: c010, J: 1.45579, J_nominal: 1.36434, J_field: 1.73014}
- {label: c007, J: 1.88669, J_nominal: 2.18066, J_field: 1.00475}
- {label: c023, J: 2.10691, J_nominal: 2.34621, J_field: 1.38898}
- {label: c024, J: 2.38802, J_nominal: 2.8334, J_field: 1.05187}
- {label: c026, J: 4.31869, J_nominal: 5.4301, J_field: 0.98446}
- {label: c006, J: 5.99261, J_nominal: 7.30671, J_field: 2.05031}
- {label: c013, J: 6.24741, J_nominal: 7.80449, J_field: 1.57616}
- {label: c009, J: 9.57818, J_nominal: 11.73722, J_field: 3.10105}
