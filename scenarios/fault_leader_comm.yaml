# Fault: the leader's messages are lost for 20 s (60-80 s); followers extrapolate its last
# predictions (controllers/guidance/follower.py, prediction_policy) (field preset, FL-MPC).
extends: S3.yaml
name: fault_leader_comm
description: "Fault: 20 s loss of the leader's messages at 60 s (field preset, FL-MPC, 3 vessels)"
plant:
  fidelity: field
  comm:
    delay: 0.05
    sender_outages: {leader: [[60.0, 80.0]]}
timing:
  duration: 150.0
