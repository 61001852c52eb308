# Fault: follower1's port surge thruster (u1) dies at t = 60 s; field conditions, FL-MPC.
# Its agent is told 0.5 s later (report_delay, the default; null = never told) and steers
# with the other three (controllers/fault_tolerance.py).
extends: S3.yaml
name: fault_thruster
description: "Fault: follower1 thruster u1 dies at 60 s (field preset, FL-MPC, 3 vessels)"
plant:
  fidelity: field
  thruster_faults:
    - {t: 60.0, vessel: follower1, thruster: 1, kind: dead}
timing:
  duration: 150.0
