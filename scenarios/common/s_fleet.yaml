# S tests: three vessels, one static object on the route (simulation, nominal plant).
# The object lies on follower1's track (2 m to starboard of the leader's route), so it has
# to be avoided in S4-S6 too, where only the followers run the local planner; the leader
# passes it with 1.4 m of clearance.
# Followers: headway 5 s, lateral offsets +2 m (starboard) and -2 m (port).
extends: marineterrein.yaml
map:
  obstacles:
    - name: moored_boat
      circle: {center: [18.0, 45.0], radius: 0.6}   # m
vessels:
  - name: leader
    role: leader
    initial: {x: 20.0, y: 10.0, psi: 1.5707963267948966}
  - name: follower1
    role: follower
    initial: {x: 18.0, y: 7.5, psi: 1.5707963267948966}
    formation: {headway: 5.0, offset: 2.0}
  - name: follower2
    role: follower
    initial: {x: 22.0, y: 7.5, psi: 1.5707963267948966}
    formation: {headway: 5.0, offset: -2.0}
