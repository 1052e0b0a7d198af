# Table I, "low obstacles": driving around the two boxes of the lower room, which are lower
# than the laser's scan plane.
extends: office.yaml
name: low_obstacles
robot:
  start: [0.8, 0.8, 0.0]
  waypoints: [[3.0, 0.8], [5.2, 1.0], [5.2, 3.0], [3.0, 3.4], [0.8, 3.2], [0.8, 1.2], [2.9, 1.7], [4.9, 2.7]]
