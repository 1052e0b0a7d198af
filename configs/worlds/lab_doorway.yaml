# Second building, "doorways": from the far side of the workshop straight through the 0.9 m
# door into the store, a turn there, and back through the door. Farther than about 1.9 m from
# the door, the sonar's 27 degree cone spans it and echoes from its frame.
extends: lab.yaml
name: lab_doorway
robot:
  start: [0.6, 2.45, 0.0]
  waypoints: [[5.0, 2.45], [5.8, 2.9], [5.8, 2.1], [5.0, 2.2], [4.5, 2.45], [0.9, 2.45], [0.8, 1.5]]
