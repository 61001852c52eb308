name: s
scenarios: [S4]
parameters:
  - {name: m11, target: vessels.all.plant_params.m11, range: [10, 14]}
design: {kind: mc, samples: 0}
