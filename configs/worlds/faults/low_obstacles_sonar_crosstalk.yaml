# Fault: bursts of sonar crosstalk (30 % of the readings replaced by spurious shorter ones)
# whenever the robot passes one of the two low boxes (../low_obstacles.yaml): along the lower
# wall (box a at 2-5 s, box b at 10-13 s) and on the final diagonal between them (box a at
# 52-57 s, box b at 60-64 s). The sonar and the camera are the only sensors that see the low
# boxes; the sonar still sees them on the passes in between (the upper leg, 28-38 s).
extends: ../low_obstacles.yaml
name: low_obstacles_sonar_crosstalk
faults:
  - {sensor: sonar, kind: crosstalk, start: 1.0, end: 6.0}
  - {sensor: sonar, kind: crosstalk, start: 9.0, end: 14.0}
  - {sensor: sonar, kind: crosstalk, start: 51.0, end: 57.0}
  - {sensor: sonar, kind: crosstalk, start: 59.0, end: 65.0}
