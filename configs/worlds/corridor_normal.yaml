# Third building, "normal environment": a loop around the meeting room's round table.
extends: corridor.yaml
name: corridor_normal
robot:
  start: [1.2, 2.75, 0.0]
  waypoints: [[4.6, 2.75], [4.8, 4.4], [4.0, 5.15], [1.6, 5.15], [1.2, 4.0], [1.4, 3.0], [2.9, 2.85]]
