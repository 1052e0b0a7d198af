# Second building, "normal environment": a loop around the workshop's pillar.
extends: lab.yaml
name: lab_normal
robot:
  start: [0.8, 1.2, 0.0]
  waypoints: [[3.0, 1.5], [3.2, 3.4], [2.4, 3.9], [0.8, 3.8], [0.7, 2.0], [1.2, 1.4], [3.0, 2.0]]
