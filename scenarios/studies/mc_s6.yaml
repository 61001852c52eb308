# Monte Carlo robustness of S6 (FL-MPC on all vessels, local planner on the followers):
# 200 samples of the plant's masses (m11, m22, m33 scaled together, x0.7-1.3), damping
# (Xu, Yv, Nr scaled independently, x0.6-1.4), thruster lag (first-order time constant;
# every run has thruster dynamics on, the other ThrusterSettings at their defaults) and a
# fixed communication delay on every link. The design model stays nominal. Uniform
# distributions, sampled once with seed 1; scenario seed 0. 120 s, warm-up 30 s.
# rigid_mass=6.0 (all runs, the nominal one too): the plant splits Table I's totals into a
# rigid hull and added mass, and needs m11 >= rigid mass and m33 >= the rigid yaw inertia;
# at the default 12 kg a lighter plant (x0.5, x0.7, x0.8) cannot be built. With 6 kg every
# level is representable; without current the plant's dynamics depend only on the totals.
name: mc_s6
description: "Monte Carlo (200) over plant mass, damping, thruster lag and comm delay on S6, 120 s"
scenarios: [S6]
overrides: [timing.duration=120, timing.kpi_warmup=30, vessels.all.plant_params.rigid_mass=6.0]
parameters:
  - name: mass
    target: [vessels.all.plant_params.m11, vessels.all.plant_params.m22, vessels.all.plant_params.m33]
    scale: [0.7, 1.3]
  - {name: Xu, target: vessels.all.plant_params.Xu, scale: [0.6, 1.4]}
  - {name: Yv, target: vessels.all.plant_params.Yv, scale: [0.6, 1.4]}
  - {name: Nr, target: vessels.all.plant_params.Nr, scale: [0.6, 1.4]}
  - {name: thruster_lag, target: plant.thrusters.time_constant, range: [0.05, 0.6]}   # s
  - {name: comm_delay, target: plant.comm.delay, range: [0.0, 0.5]}                    # s
design: {kind: mc, samples: 200, seed: 1}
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
