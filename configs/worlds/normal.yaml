# Table I, "normal environment": ordinary driving around the upper office room.
extends: office.yaml
name: normal
robot:
  start: [1.5, 5.4, 0.0]
  waypoints: [[4.8, 5.4], [5.2, 7.0], [3.0, 7.6], [1.6, 7.4], [1.5, 5.6], [3.0, 6.4]]
