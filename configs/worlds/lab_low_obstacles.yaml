# Second building, "low obstacles": around the store's two crates, which are lower than the
# laser's scan plane.
extends: lab.yaml
name: lab_low_obstacles
robot:
  start: [4.6, 0.6, 0.0]
  waypoints: [[6.4, 0.7], [6.5, 2.4], [5.0, 2.6], [4.6, 3.8], [6.3, 4.0], [6.6, 3.0], [4.8, 2.3], [4.5, 1.0]]
