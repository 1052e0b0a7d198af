# Fault: the laser returns only max range (every beam reads "no return") while the robot drives
# up through the door (../doorway.yaml: through the door at about 13 s), from about 1.2 m before
# the door to 1.8 m past it. On the way back (41-51 s) the laser works and sees the door again.
# See doorway_laser_maxrange.yaml for the same fault on both passes.
extends: ../doorway.yaml
name: doorway_laser_maxrange_once
faults:
  - {sensor: laser, kind: max_range, start: 9.0, end: 19.0}    # y 3.3 -> 6.3, going up
