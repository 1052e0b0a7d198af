# Table I in a third building (not in the paper): the same rows and columns as
# paper-table1.yaml, along the corridor of configs/worlds/corridor.yaml (a 2 m corridor with
# two rooms off it, a fire partition across it at 59 degrees with a 1.0 m door, a round table,
# a cabinet, a smooth radiator, a 12 cm tray and a 25 cm crate below the laser plane).
# Its logs are simulated, not committed; make them first (about 15 s):
#
#   mkdir -p out/third-building/logs
#   for s in corridor_normal corridor_doorway corridor_low_obstacles; do
#     occfuse simulate configs/worlds/$s.yaml -o out/third-building/logs/$s.mcap --seed 0
#   done
#   occfuse run configs/third-building.yaml -j 2           (writes out/third-building/)
#
# The robot and sensors are the office's, so the office's calibration applies. Start and goal
# lie at least 0.7 m from the nearest obstacle. The oblique door leaves little room: a plan on
# the 5 cm pattern grid itself keeps 4.47 cells, against the 4 a pass needs. Paths are relative
# to this file.
name: third-building
output: ../out/third-building

inputs:
  situations:
    normal:
      label: normal env.
      log: ../out/third-building/logs/corridor_normal.mcap
      pattern: ../out/third-building/logs/corridor_normal.pattern.npz
      start: [1.3, 2.8]           # across the meeting room, past the round table
      goal: [4.6, 5.1]
    doorway:
      label: doorways
      log: ../out/third-building/logs/corridor_doorway.mcap
      pattern: ../out/third-building/logs/corridor_doorway.pattern.npz
      start: [4.0, 1.0]           # along the corridor through the oblique 1.0 m fire door
      goal: [8.8, 1.0]
    low_obstacles:
      label: low obstacles
      log: ../out/third-building/logs/corridor_low_obstacles.mcap
      pattern: ../out/third-building/logs/corridor_low_obstacles.pattern.npz
      start: [6.3, 4.0]           # along the row of the tray and the crate
      goal: [9.2, 4.1]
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
