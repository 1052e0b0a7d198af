# Table I, "doorways": from the lower room through the 1 m door, a loop in the upper room, and
# back through the door.
extends: office.yaml
name: doorway
robot:
  start: [1.2, 3.3, 0.0]
  waypoints: [[3.0, 3.0], [3.0, 6.0], [4.5, 6.8], [4.6, 5.6], [3.0, 5.4], [3.0, 3.2], [4.8, 3.0]]
