# The main job: the paper's Table I on the three sample logs.
#
#   occfuse run configs/paper-table1.yaml            (writes out/paper-table1/)
#
# Every sensor and fusion method of Table I (rows) in the three situations (columns: normal
# environment, doorways, low obstacles), planned with the paper's robot (0.4 m diameter) on
# 10 cm cells and scored by path safety against the pattern grids (eq. 28-29), plus our own
# method. Paths below are relative to this file.
name: paper-table1
output: ../out/paper-table1

inputs:
  situations:
    normal:
      label: normal env.
      log: ../sample_logs/normal.mcap
      pattern: ../sample_logs/normal.pattern.npz
      start: [1.2, 5.2]           # across the upper room, past the cabinet and the desk
      goal: [5.2, 7.6]
    doorway:
      label: doorways
      log: ../sample_logs/doorway.mcap
      pattern: ../sample_logs/doorway.pattern.npz
      start: [3.0, 3.0]           # from the lower room through the 1 m door (clear of the
      goal: [3.0, 7.2]            # low boxes, which are the next column's test)
    low_obstacles:
      label: low obstacles
      log: ../sample_logs/low_obstacles.mcap
      pattern: ../sample_logs/low_obstacles.pattern.npz
      start: [0.8, 2.0]           # along the row of the two low boxes
      goal: [5.2, 1.6]
  calibration:
    # The camera as calibrated from the calibration logs (occfuse calibrate distortion and
    # ground); the profile is the Gaussian floor colour taken from each log's first images.
    camera: ../sample_logs/calib_pattern.truth.yaml
    distortion_pattern: ../sample_logs/calib_pattern.png
    ground_log: ../sample_logs/calib_ground.mcap

stages:
  build-grid:
    resolution: 0.1               # the paper's 10 cm cells
  fuse: {}                        # each method's defaults (see occfuse fuse --help)
  plan:
    robot_radius: 0.2             # the paper's robot: 4 cells across
    safe_distance: 0.3
    solver: exact
    path: gradient                # along the field's gradient (cells: 8-neighbour steps)
  evaluate:
    robot_radius: 0.2
    cell_size: 0.1                # safety reported in 10 cm cells, as in Table I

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
