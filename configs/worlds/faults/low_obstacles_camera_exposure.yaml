# Fault: the camera's exposure fails while the robot passes the low boxes (../low_obstacles.yaml):
# over-exposed frames (3.5x gain: the floor burns out to white) past box a, under-exposed ones
# (0.15x: nearly black) past box b, on the lower leg and again on the final diagonal. The sonar
# still sees the boxes; the laser never does (they are below its scan plane).
extends: ../low_obstacles.yaml
name: low_obstacles_camera_exposure
faults:
  - {sensor: camera, kind: overexposed, start: 1.0, end: 6.0}
  - {sensor: camera, kind: underexposed, start: 9.0, end: 14.0}
  - {sensor: camera, kind: overexposed, start: 51.0, end: 57.0}
  - {sensor: camera, kind: underexposed, start: 59.0, end: 65.0}
