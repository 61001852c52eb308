# Straight Amsterdam canal section, 20 m between quays, with a bridge whose opening is
# 8 m wide (piers from the quays to y = -4 m and from y = +4 m). NED, m.
name: canal_bridge
description: Straight canal 20 m wide, 200 m long, bridge opening 8 m wide at x = 100 m
wall_thickness: 0.6
wall_height: 1.0
walls:
  - name: west_quay
    points: [[0, -10], [200, -10]]
  - name: east_quay
    points: [[0, 10], [200, 10]]
obstacles:
  - name: bridge_pier_west
    polygon: [[98, -10], [102, -10], [102, -4], [98, -4]]
  - name: bridge_pier_east
    polygon: [[98, 4], [102, 4], [102, 10], [98, 10]]
water: {x: [-10, 210], y: [-15, 15]}
