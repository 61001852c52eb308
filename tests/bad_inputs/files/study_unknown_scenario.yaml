name: s
scenarios: [S9]
parameters:
  - {name: m11, target: vessels.all.plant_params.m11, scale: [0.9, 1.1]}
design: {kind: oat}
