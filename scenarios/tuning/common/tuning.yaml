# Shared by the tuning scenarios (scenarios/tuning/T*.yaml, used by `testbed tune`): guidance,
# timing. They are NOT the paper's tests: other routes, another map, other seeds, shorter runs,
# so that settings tuned on them are judged on S1-S6 / E2-E6 without having seen them.
# NED, SI units. The controller is set by `testbed tune` on every vessel.
guidance:
  d_safe: 1.5         # m
  point_spacing: 1.0  # m
timing:
  physics_dt: 0.004   # s
  control_period: 0.5 # s (2 Hz, as the paper)
  duration: 150.0     # s
  kpi_warmup: 30.0    # s
