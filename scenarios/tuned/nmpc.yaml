# Tuned settings of nmpc: written by `testbed tune nmpc`; do not edit by
# hand (rerun the tune). `testbed run --tuned` and `testbed reproduce` apply `settings` to every
# vessel sailing nmpc; `draws` are the scores of every feasible candidate.
controller: nmpc
settings:
  q_diag: [1.126, 1.126, 0.1369]
  r_diag: [0.004583, 0.004583, 0.004583, 0.004583]
  terminal_weight: 9.529
lag_aware: true
provenance:
  tool: testbed tune (testbed/studies/tune.py)
  command: testbed tune nmpc --workers 1 --out out/tune
  method: hand-set defaults + scrambled Latin hypercube (scipy.stats.qmc, seed 0) for 50% of the candidates, then
    a (1+4) evolution strategy in the unit cube (sigma0 0.2, x1.5 / x0.6)
  budget_runs: 120
  runs_per_candidate: 3
  candidates: 40
  feasible_candidates: 39
  scenarios: [T1_basin.yaml, T2_canal.yaml, T3_field.yaml]
  seeds: each scenario's own
  overrides: []
  objective: mean of KPI / max(reference, floor) over every (scenario, seed, vessel, KPI eq. 33-37), reference =
    hand-set pi on the same scenario and seed, floor = 0.1 x the reference KPI's median
  constraints: status ok, min_separation >= d_safe, no vessel/wall/obstacle contact in every run
  best:
    label: c036
    J: 0.68598839693484
    J_nominal: 0.5750337059044193
    J_field: 1.018852470026102
    feasible: true
    values: {q_xy: 1.126, q_psi: 0.1369, r: 0.004583, terminal_weight: 9.529}
  hand_set: {J: 1.216908316267368, J_nominal: 0.8780623906733388, J_field: 2.2334460930494555, feasible: true}
  date: '2026-12-16T17:29:25+00:00'
  code_version: [3b8c75ac07f8e0e05ad9f44af01db373b03ab926+src.ab58a880bd76]
  wall_time_s: 1711.7
  workers: 1
  spec: tune.yaml
draws:
- {label: c036, J: 0.68599, J_nominal: 0.57503, J_field: 1.01885}
- {label: c030, J: 0.68962, J_nominal: 0.57882, J_field: 1.02202}
- {label: c028, J: 0.69321, J_nominal: 0.57434, J_field: 1.04984}
- {label: c032, J: 0.69418, J_nominal: 0.57641, J_field: 1.04749}
- {label: c033, J: 0.70403, J_nominal: 0.56521, J_field: 1.12051}
- {label: c039, J: 0.71166, J_nominal: 0.57382, J_field: 1.1252}
- {label: c031, J: 0.71259, J_nominal: 0.6012, J_field: 1.04676}
- {label: c010, J: 0.71466, J_nominal: 0.60178, J_field: 1.0533}
- {label: c026, J: 0.71527, J_nominal: 0.56291, J_field: 1.17234}
- {label: c014, J: 0.72479, J_nominal: 0.56937, J_field: 1.19105}
- {label: c038, J: 0.73616, J_nominal: 0.65063, J_field: 0.99275}
- {label: c029, J: 0.73787, J_nominal: 0.6193, J_field: 1.09358}
- {label: c024, J: 0.76716, J_nominal: 0.66641, J_field: 1.06941}
- {label: c016, J: 0.77315, J_nominal: 0.67192, J_field: 1.07685}
- {label: c035, J: 0.80596, J_nominal: 0.68557, J_field: 1.16713}
- {label: c027, J: 0.82041, J_nominal: 0.71897, J_field: 1.12473}
- {label: c034, J: 0.82256, J_nominal: 0.70029, J_field: 1.18936}
- {label: c012, J: 0.82523, J_nominal: 0.71951, J_field: 1.14239}
- {label: c011, J: 0.82752, J_nominal: 0.70808, J_field: 1.18583}
- {label: c037, J: 0.84023, J_nominal: 0.74578, J_field: 1.12358}
- {label: c020, J: 0.8482, J_nominal: 0.71344, J_field: 1.25247}
- {label: c021, J: 0.8696, J_nominal: 0.67529, J_field: 1.45251}
- {label: c008, J: 0.8856, J_nominal: 0.71021, J_field: 1.41179}
- {label: c025, J: 1.01851, J_nominal: 0.87686, J_field: 1.44346}
- {label: c017, J: 1.06154, J_nominal: 0.71903, J_field: 2.08909}
- {label: c007, J: 1.06204, J_nominal: 0.80838, J_field: 1.82303}
- {label: c023, J: 1.0666, J_nominal: 0.85612, J_field: 1.69805}
- {label: c006, J: 1.08074, J_nominal: 0.95797, J_field: 1.44902}
- {label: c000, J: 1.21691, J_nominal: 0.87806, J_field: 2.23345}
- {label: c002, J: 1.31663, J_nominal: 0.88141, J_field: 2.62229}
- {label: c022, J: 1.31954, J_nominal: 0.97516, J_field: 2.3527}
- {label: c009, J: 1.46571, J_nominal: 0.93976, J_field: 3.04354}
- {label: c001, J: 1.8213, J_nominal: 1.09674, J_field: 3.99495}
- {label: c015, J: 1.87532, J_nominal: 1.07864, J_field: 4.26537}
- {label: c018, J: 2.97721, J_nominal: 1.29282, J_field: 8.03036}
- {label: c013, J: 4.05788, J_nominal: 1.82017, J_field: 10.77101}
- {label: c005, J: 5.12492, J_nominal: 6.31116, J_field: 1.56621}
- {label: c019, J: 5.68299, J_nominal: 2.35751, J_field: 15.65941}
- {label: c004, J: 5.93688, J_nominal: 2.54651, J_field: 16.10798}
