# Fault: a 10 s GNSS dropout on every vessel (60-70 s); agents run on their EKF's
# prediction from compass, gyro and thrust (field preset, FL-MPC, 3 vessels).
extends: S3.yaml
name: fault_gnss_dropout
description: "Fault: 10 s GNSS dropout at 60 s on all vessels (field preset, EKF dead reckoning)"
plant:
  fidelity: field
  sensors:
    gnss: rtk
    gnss_dropouts: [[60.0, 70.0]]
timing:
  duration: 150.0
