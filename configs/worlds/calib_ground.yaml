# The paper's ground-plane calibration (Section II-A): the robot stands still while a reference
# box is placed at twelve positions in front of it, each for 2 s, seen by camera and laser.
# occfuse calibrate ground fits the floor parameters from these passes.
extends: office.yaml
name: calib_ground
robot:
  start: [1.0, 1.0, 0.0]
  waypoints: []
  duration: 24.0
obstacles:
  # the office's furniture is replaced by the reference box alone (lists replace whole)
  - {name: ref_01, polygon: [[2.00, 0.70], [2.30, 0.70], [2.30, 1.00], [2.00, 1.00]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [0.0, 2.0]}
  - {name: ref_02, polygon: [[2.00, 1.10], [2.30, 1.10], [2.30, 1.40], [2.00, 1.40]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [2.0, 4.0]}
  - {name: ref_03, polygon: [[2.50, 0.40], [2.80, 0.40], [2.80, 0.70], [2.50, 0.70]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [4.0, 6.0]}
  - {name: ref_04, polygon: [[2.50, 0.90], [2.80, 0.90], [2.80, 1.20], [2.50, 1.20]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [6.0, 8.0]}
  - {name: ref_05, polygon: [[2.50, 1.40], [2.80, 1.40], [2.80, 1.70], [2.50, 1.70]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [8.0, 10.0]}
  - {name: ref_06, polygon: [[3.10, 0.20], [3.40, 0.20], [3.40, 0.50], [3.10, 0.50]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [10.0, 12.0]}
  - {name: ref_07, polygon: [[3.10, 0.85], [3.40, 0.85], [3.40, 1.15], [3.10, 1.15]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [12.0, 14.0]}
  - {name: ref_08, polygon: [[3.10, 1.50], [3.40, 1.50], [3.40, 1.80], [3.10, 1.80]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [14.0, 16.0]}
  - {name: ref_09, polygon: [[3.80, 0.10], [4.10, 0.10], [4.10, 0.40], [3.80, 0.40]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [16.0, 18.0]}
  - {name: ref_10, polygon: [[3.80, 0.85], [4.10, 0.85], [4.10, 1.15], [3.80, 1.15]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [18.0, 20.0]}
  - {name: ref_11, polygon: [[3.80, 1.60], [4.10, 1.60], [4.10, 1.90], [3.80, 1.90]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [20.0, 22.0]}
  - {name: ref_12, polygon: [[4.60, 0.85], [4.90, 0.85], [4.90, 1.15], [4.60, 1.15]], height: 0.4, colour: {rgb: [200, 40, 40]}, present: [22.0, 24.0]}
