extends: S1
name: unknown_controller
vessels:
  - {name: leader, controller: {name: warp_drive}}
