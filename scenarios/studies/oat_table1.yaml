# One-at-a-time sensitivity to Table I of van Pampus et al. (ECC 2021): the PLANT's m11, m22,
# m33, Xu, Yv and Nr at 0.5, 0.8, 1.2 and 1.5 of the identified value, on every vessel, one
# parameter at a time; the controllers' design model stays nominal (design_params untouched),
# so each run is a model mismatch of -50 %, -20 %, +20 % or +50 %.
# Cases: S3 (FL-MPC on all vessels) and S2 (NMPC on all vessels), local planner on all vessels.
# Shortened to 120 s (warm-up 30 s) from the scenarios' 300 s: 2 x (1 + 6 x 4) = 50 runs.
# rigid_mass=6.0 (all runs, the nominal one too): the plant splits Table I's totals into a
# rigid hull and added mass, and needs m11 >= rigid mass and m33 >= the rigid yaw inertia;
# at the default 12 kg a lighter plant (x0.5, x0.7, x0.8) cannot be built. With 6 kg every
# level is representable; without current the plant's dynamics depend only on the totals.
name: oat_table1
description: "Table I plant parameters +-20 % and +-50 % one at a time on S3 (FL-MPC) and S2 (NMPC), 120 s"
scenarios: [S3, S2]
overrides: [timing.duration=120, timing.kpi_warmup=30, vessels.all.plant_params.rigid_mass=6.0]
parameters:
  - {name: m11, target: vessels.all.plant_params.m11, scale: [0.5, 0.8, 1.2, 1.5]}
  # m22 cannot go below m11 in the plant (sway added mass is a tendon armature m22 - m11 >= 0):
  # its lowest level is 0.56 (m22 = 13.06 kg, just above m11 = 12.98 kg) instead of 0.5.
  - {name: m22, target: vessels.all.plant_params.m22, scale: [0.56, 0.8, 1.2, 1.5]}
  - {name: m33, target: vessels.all.plant_params.m33, scale: [0.5, 0.8, 1.2, 1.5]}
  - {name: Xu, target: vessels.all.plant_params.Xu, scale: [0.5, 0.8, 1.2, 1.5]}
  - {name: Yv, target: vessels.all.plant_params.Yv, scale: [0.5, 0.8, 1.2, 1.5]}
  - {name: Nr, target: vessels.all.plant_params.Nr, scale: [0.5, 0.8, 1.2, 1.5]}
design: {kind: oat}
metrics:
  - {name: guidance_rmse, path: vessels.*.guidance_rmse, agg: mean}    # m
  - {name: control_rmse, path: vessels.*.control_rmse, agg: mean}      # m
  - {name: control_rmse_max, path: vessels.*.control_rmse, agg: max}   # m
  - {name: heading_rmse, path: vessels.*.heading_rmse, agg: mean}      # rad
  - {name: thrust_effort, path: vessels.*.thrust_effort, agg: mean}    # N
  - {name: thrust_change, path: vessels.*.thrust_change, agg: mean}    # N
  - {name: min_separation, path: min_separation}                       # m
thresholds:
  - "min_separation >= d_safe"
  - "vessel_contacts == 0"
  - "wall_contacts == 0"
  - "obstacle_contacts == 0"
