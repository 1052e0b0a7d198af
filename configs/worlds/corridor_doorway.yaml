# Third building, "doorways": from the far end of the corridor along its axis through the
# oblique 1.0 m door of the fire partition, a turn at the other end, and back. Farther than
# about 2.1 m from the door the sonar's 27 degree cone spans it and echoes from its frame.
extends: corridor.yaml
name: corridor_doorway
robot:
  start: [0.6, 1.0, 0.0]
  waypoints: [[9.0, 1.0], [9.35, 1.4], [9.0, 1.65], [8.6, 1.25], [7.6, 1.0], [0.9, 1.0], [0.8, 1.4]]
