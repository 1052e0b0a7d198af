# Fault: the laser returns only max range (every beam reads "no return") on both passes through
# the door, from about 1.5 m before the door to 1.5 m past it. The drive is the doorway
# situation's (../doorway.yaml): up through the door at about 13 s, back down at about 46 s.
# The sonar still sees the walls and the door jambs; the laser sees them only from afar, before
# and after the windows. A blind scan frees its beams up to the laser model's clear_range, so
# a laser grid that trusts it wipes the door's walls.
extends: ../doorway.yaml
name: doorway_laser_maxrange
faults:
  - {sensor: laser, kind: max_range, start: 9.0, end: 19.0}    # y 3.3 -> 6.3, going up
  - {sensor: laser, kind: max_range, start: 41.0, end: 51.0}   # y 5.7 -> 2.7, coming back
