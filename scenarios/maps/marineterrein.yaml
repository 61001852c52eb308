# Marineterrein-like basin, Amsterdam (in front of the AMS Institute), simplified.
# NED, m: x north, y east. About 120 m (east-west) x 70 m (north-south); quays on the
# west, south and east sides, open to the IJ on the north side.
name: marineterrein
description: Basin about 120 m x 70 m with quays on three sides, open to the IJ (north)
wall_thickness: 1.0   # m
wall_height: 1.0      # m above the waterline
walls:
  - name: west_quay
    points: [[75, 0], [0, 0]]
  - name: south_quay
    points: [[0, 0], [0, 120]]
  - name: east_quay
    points: [[0, 120], [75, 120]]
obstacles:
  - name: jetty
    polygon: [[0.5, 58], [9, 58], [9, 60], [0.5, 60]]   # short jetty on the south quay
water: {x: [-5, 110], y: [-5, 125]}
