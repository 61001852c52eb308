# Tiny study for the tests (tests/test_sweep.py): S4 (PI, local planner on the followers
# only, the cheapest fleet), 8 s, the plant's surge mass m11 at 0.8 and 1.2 of Table I on
# every vessel, one at a time: 3 runs (nominal, m11=0.8, m11=1.2).
# rigid_mass=6.0 (all runs, the nominal one too): the plant splits Table I's totals into a
# rigid hull and added mass, and needs m11 >= rigid mass and m33 >= the rigid yaw inertia;
# at the default 12 kg a lighter plant (x0.5, x0.7, x0.8) cannot be built. With 6 kg every
# level is representable; without current the plant's dynamics depend only on the totals.
name: tiny
description: "Test study: plant m11 x0.8 / x1.2 on S4, 8 s"
scenarios: [S4]
overrides: [timing.duration=8, timing.kpi_warmup=2, vessels.all.plant_params.rigid_mass=6.0]
parameters:
  - name: m11
    target: vessels.all.plant_params.m11
    scale: [0.8, 1.2]
design: {kind: oat}
metrics:
  - {name: control_rmse, path: vessels.*.control_rmse, agg: mean}
  - {name: thrust_effort, path: vessels.*.thrust_effort, agg: mean}
  - {name: min_separation, path: min_separation}
thresholds:
  - "min_separation >= d_safe"
  - "vessel_contacts == 0"
