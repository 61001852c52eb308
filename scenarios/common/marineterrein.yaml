# Shared by S1-S6 and E2-E6: the Marineterrein basin, the leader's route in front of the
# AMS Institute, timing and guidance. NED, SI units.
map:
  name: marineterrein
route:
  # about 124 m: east along the basin, a turn to the north-east, then north to the IJ
  waypoints: [[20, 10], [20, 80], [35, 105], [60, 105]]
  speed: 0.5          # m/s
  closed: false
guidance:
  d_safe: 1.5         # m
  point_spacing: 1.0  # m
timing:
  physics_dt: 0.004   # s
  control_period: 0.5 # s (2 Hz, as the paper)
  duration: 300.0     # s
  kpi_warmup: 60.0    # s
seed: 0
