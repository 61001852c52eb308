# Sweep benchmark (issue 15, "Sweeps"): 20 Monte Carlo samples of mc_s6.yaml's mismatch at
# 300 s, to compare runs/min on 1 and 2 workers:
#   testbed sweep scenarios/studies/bench_sweep_s6.yaml --out out/sw1 --workers 1 --no-report
#   testbed sweep scenarios/studies/bench_sweep_s6.yaml --out out/sw2 --workers 2 --no-report
# Measured one after the other on the idle AMD EPYC 2-core VM (2026-12-23): 541 s (2.2
# runs/min) on 1 worker, 271 s (4.4 runs/min) on 2: 2.0x.
name: bench_sweep_s6
description: "sweep bench: 20 MC samples on S6, 300 s"
scenarios: [S6]
overrides: [timing.duration=300, timing.kpi_warmup=30, vessels.all.plant_params.rigid_mass=6.0]
parameters:
  - name: mass
    target: [vessels.all.plant_params.m11, vessels.all.plant_params.m22, vessels.all.plant_params.m33]
    scale: [0.7, 1.3]
  - {name: Xu, target: vessels.all.plant_params.Xu, scale: [0.6, 1.4]}
  - {name: Yv, target: vessels.all.plant_params.Yv, scale: [0.6, 1.4]}
  - {name: Nr, target: vessels.all.plant_params.Nr, scale: [0.6, 1.4]}
  - {name: thruster_lag, target: plant.thrusters.time_constant, range: [0.05, 0.6]}   # s
  - {name: comm_delay, target: plant.comm.delay, range: [0.0, 0.5]}                    # s
design: {kind: mc, samples: 20, seed: 1}
metrics:
  - {name: guidance_rmse, path: vessels.*.guidance_rmse, agg: mean}    # m
  - {name: control_rmse, path: vessels.*.control_rmse, agg: mean}      # m
  - {name: control_rmse_max, path: vessels.*.control_rmse, agg: max}   # m
  - {name: heading_rmse, path: vessels.*.heading_rmse, agg: mean}      # rad
  - {name: thrust_effort, path: vessels.*.thrust_effort, agg: mean}    # N
  - {name: min_separation, path: min_separation}                       # m
thresholds:
  - "min_separation >= d_safe"
  - "vessel_contacts == 0"
  - "wall_contacts == 0"
  - "obstacle_contacts == 0"
  - "control_rmse_max <= 1.0"
