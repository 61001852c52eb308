name: broken
vessels: [unclosed
  - {name: x
