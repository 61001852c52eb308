extends: S1
name: in_wall
vessels:
  - {name: leader, initial: {x: 30.0, y: -0.2}}
