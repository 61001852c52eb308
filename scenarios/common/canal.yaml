# Shared by the scenarios beyond the paper in the canal map: the straight Amsterdam canal
# section (20 m between quays, 200 m long) with a bridge whose opening is 8 m wide at
# x = 98..102 m (scenarios/maps/canal_bridge.yaml). Timing and guidance as the paper's
# matrix; the formation guidance is the safe extension of eq. (14)-(16) and the local
# planner's safe fallback chain (README "Formations at scale"). NED, SI units.
map:
  name: canal_bridge
guidance:
  d_safe: 1.5         # m
  point_spacing: 1.0  # m
  follower:
    spacing: safe     # eq. (14')-(16'): distance headway below the route speed, slots kept clear
timing:
  physics_dt: 0.004   # s
  control_period: 0.5 # s (2 Hz, as the paper)
  duration: 480.0     # s
  kpi_warmup: 60.0    # s
seed: 0
