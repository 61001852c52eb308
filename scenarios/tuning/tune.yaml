# The tuning protocol of `testbed tune CONTROLLER` (testbed/studies/tune.py explains each
# field). One protocol for every controller: the same scenarios, seeds, objective,
# constraints, method and budget of runs; only the parameter space is the controller's own
# (its free parameters, where the paper is silent, and its allocation's).
name: tune
description: "Tuning of PI, NMPC and FL-MPC on scenarios that are not the paper's tests"
scenarios: [T1_basin.yaml, T2_canal.yaml, T3_field.yaml]
seeds: null              # each scenario's own seed (11, 12, 13)
reference: pi            # hand-set PI on the same scenario and seed normalises every KPI
floor_fraction: 0.1      # floor on a reference KPI: 10 % of its median over the reference runs
budget: 120              # runs per controller: 40 candidates x 3 scenarios
initial_fraction: 0.5    # hand-set defaults + Latin hypercube: the first half of the candidates
batch: 4                 # candidates per evolution-strategy round
design_seed: 0
sigma0: 0.2
lag_aware: true          # field plant: the allocation's lag model = the thrusters' time constant
controllers:
  pi:
    - {name: k_pos_xy, keys: [k_pos.0, k_pos.1], range: [0.1, 2.0], log: true}    # 1/s
    - {name: k_pos_psi, keys: k_pos.2, range: [0.2, 3.0], log: true}              # 1/s
    - {name: kp_scale, keys: "kp.*", scale: [0.3, 1.6], log: true}                # x (15, 25, 3); yaw < 5.1 stable
    - {name: ki_scale, keys: "ki.*", scale: [0.1, 4.0], log: true}                # x (4, 6, 1)
    - {name: wd, keys: "allocation.wd_diag.*", range: [0.1, 100.0], log: true}     # 1/N^2
    - {name: wrench_scale, keys: "allocation.wrench_weight.*", scale: [0.1, 10.0], log: true}  # x (40, 40, 160)
  nmpc:
    - {name: q_xy, keys: [q_diag.0, q_diag.1], range: [0.1, 10.0], log: true}    # 1/m^2
    - {name: q_psi, keys: q_diag.2, range: [0.01, 10.0], log: true}             # 1/rad^2
    - {name: r, keys: "r_diag.*", range: [1.0e-5, 0.1], log: true}              # 1/N^2
    - {name: terminal_weight, keys: terminal_weight, range: [1.0, 30.0], log: true}
  flmpc:
    - {name: velocity_reference, keys: velocity_reference, choices: [paper, correction]}
    - {name: beta, keys: beta, range: [1.0, 10.0], log: true}
    - {name: a, keys: "a_diag.*", range: [0.1, 2.0], log: true}                  # 1/s, A = -a I
    - {name: q_r, keys: q_diag.2, range: [0.1, 10.0], log: true}                # s^2/rad^2 (u, v weights 1)
    - {name: zeta_weight, keys: zeta_weight, range: [0.01, 10.0], log: true}
    - {name: wd, keys: "allocation.wd_diag.*", range: [0.1, 100.0], log: true}   # 1/N^2
    - {name: wrench_scale, keys: "allocation.wrench_weight.*", scale: [0.1, 10.0], log: true}
