# Fault: the laser topic drops out for 20 s (no /scan messages at all) while the robot drives up
# through the door and turns in the upper room (../doorway.yaml: through the door at about
# 13 s). The laser sees the door again on the way back; the sonar and camera run throughout.
extends: ../doorway.yaml
name: doorway_laser_dropout
faults:
  - {sensor: laser, kind: dropout, start: 6.0, end: 26.0}
