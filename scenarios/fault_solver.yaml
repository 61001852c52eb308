# Fault: follower1's NMPC is forced to fail for 10 s (60-70 s); it uses its documented
# fallback (the shifted previous plan; zero thrust when none) (nominal plant, NMPC).
extends: S2.yaml
name: fault_solver
description: "Fault: follower1's NMPC forced to fail 60-70 s (fallback: shifted previous plan)"
plant:
  solver_faults:
    - {t0: 60.0, t1: 70.0, vessel: follower1}
timing:
  duration: 150.0
