# Table I in a second building (not in the paper): the same rows and columns as
# paper-table1.yaml, in the lab of configs/worlds/lab.yaml (a partition with a 0.9 m door
# crossed along x, a pillar, a shelf, a workbench and two 20 cm crates below the laser plane).
# Its logs are simulated, not committed; make them first (about 10 s):
#
#   mkdir -p out/second-building/logs
#   for s in lab_normal lab_doorway lab_low_obstacles; do
#     occfuse simulate configs/worlds/$s.yaml -o out/second-building/logs/$s.mcap --seed 0
#   done
#   occfuse run configs/second-building.yaml -j 2          (writes out/second-building/)
#
# The robot and sensors are the office's, so the office's calibration applies. Start and goal
# lie 0.7-0.8 m from the nearest obstacle, as in the office. Paths are relative to this file.
name: second-building
output: ../out/second-building

inputs:
  situations:
    normal:
      label: normal env.
      log: ../out/second-building/logs/lab_normal.mcap
      pattern: ../out/second-building/logs/lab_normal.pattern.npz
      start: [0.7, 1.4]           # across the workshop, past the pillar
      goal: [3.3, 3.3]
    doorway:
      label: doorways
      log: ../out/second-building/logs/lab_doorway.mcap
      pattern: ../out/second-building/logs/lab_doorway.pattern.npz
      start: [1.6, 2.45]          # from the workshop through the 0.9 m door into the store
      goal: [5.6, 2.45]
    low_obstacles:
      label: low obstacles
      log: ../out/second-building/logs/lab_low_obstacles.mcap
      pattern: ../out/second-building/logs/lab_low_obstacles.pattern.npz
      start: [4.7, 2.4]           # between the two crates
      goal: [6.3, 1.4]
  calibration:
    camera: ../sample_logs/calib_pattern.truth.yaml
    distortion_pattern: ../sample_logs/calib_pattern.png
    ground_log: ../sample_logs/calib_ground.mcap

stages:
  build-grid:
    resolution: 0.1
  fuse: {}
  plan:
    robot_radius: 0.2
    safe_distance: 0.3
    solver: exact
    path: gradient                # along the field's gradient (cells: 8-neighbour steps)
  evaluate:
    robot_radius: 0.2
    cell_size: 0.1

matrix:
  situations: [normal, doorway, low_obstacles]
  methods:
    - {label: sonar, sensors: [sonar]}
    - {label: laser, sensors: [laser]}
    - {label: camera, sensors: [camera]}
    - {label: "sonar+laser, one grid", sensors: [sonar, laser], method: one-grid}
    - {label: "sonar+laser, one grid and filtration", sensors: [sonar, laser], method: one-grid-filtered}
    - {label: "sonar+laser, two grids", sensors: [sonar, laser], method: two-grid}
    - {label: "sonar+laser, two grids, different accuracy", sensors: [sonar, laser], method: two-grid-acc}
    - {label: "sonar+laser, two grids and filtration", sensors: [sonar, laser], method: two-grid-filtered}
    - {label: "sonar+laser, two grids and filtration, different accuracy", sensors: [sonar, laser], method: two-grid-filtered-acc}
    - {label: "camera+sonar, one grid", sensors: [camera, sonar], method: one-grid}
    - {label: "camera+sonar, two grids", sensors: [camera, sonar], method: two-grid}
    - {label: "camera+sonar, two grids, different accuracy", sensors: [camera, sonar], method: two-grid-acc}
    - {label: "ours: occfuse-evidence, sonar+laser", sensors: [sonar, laser], method: occfuse-evidence}
    - {label: "ours: occfuse-evidence, camera+sonar", sensors: [camera, sonar], method: occfuse-evidence}
    - {label: "ours: occfuse-evidence, sonar+laser+camera", sensors: [sonar, laser, camera], method: occfuse-evidence}
