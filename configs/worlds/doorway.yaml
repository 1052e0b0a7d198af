# Table I, "doorways": from the far end of the lower room straight through the 1 m door, a turn
# in the upper room, and back through the door to the far end. Approaching from farther than
# about 2 m, the sonar's 27 degree cone spans the door and echoes from its frame.
extends: office.yaml
name: doorway
robot:
  start: [3.0, 0.6, 1.5708]
  waypoints: [[3.0, 7.3], [3.7, 7.9], [4.3, 7.3], [3.7, 6.8], [3.0, 6.0], [3.0, 0.9], [2.0, 0.7], [1.2, 1.2]]
