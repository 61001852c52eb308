# Shared by the scenarios beyond the paper in the Marineterrein basin (the map of S1-S6 and
# E2-E6, scenarios/maps/marineterrein.yaml): timing and guidance as the paper's matrix, the
# safe extension of eq. (14)-(16) and the local planner's safe fallback chain (README
# "Formations at scale"). NED, SI units.
map:
  name: marineterrein
guidance:
  d_safe: 1.5         # m
  point_spacing: 1.0  # m
  follower:
    spacing: safe     # eq. (14')-(16'): distance headway below the route speed, slots kept clear
timing:
  physics_dt: 0.004   # s
  control_period: 0.5 # s (2 Hz, as the paper)
  duration: 300.0     # s
  kpi_warmup: 60.0    # s
seed: 0
