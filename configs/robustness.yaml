# Sensor faults: the paper's robustness claim, measured.
#
#   python -m occfuse.stages.fault_samples out/fault_logs     (once: writes the fault logs)
#   occfuse run configs/robustness.yaml -j 2               (writes out/robustness/, ~30 s)
#
# Run from the checkout's root: the fault logs are read from out/fault_logs/. They are the
# sample situations with the simulator's fault injection (configs/worlds/faults/*.yaml), not
# committed; the first command makes them (about 15 s, 21 MB, seed 0) with their pattern grids
# and truth files beside them. Each column is one fault, each row a sensor alone or a fusion
# method; cells are min / average path safety in 10 cm cells (eq. 28-29), `!` where the path
# comes closer to an obstacle than the robot radius (2 cells), `no path` / `blocked` where the
# grid leaves no way through. Per-sensor health (readings used, at max range, invalid, without
# pose, filtered) is in each job's grid.npz meta and in `occfuse build-grid --json`.
#
# The claim: a fused method keeps min safety >= 2 cells in every fault where at least one of
# its sensors still sees each obstacle. Measured with the default models (the table of the run):
#
# - Holds for every sonar+laser fusion method (one grid and filtration, two grids and
#   filtration with and without different accuracy, occfuse-evidence with and without the
#   camera) in all five faults: laser blind through the door (once, and both ways), laser topic
#   dropped 20 s, sonar crosstalk at the boxes, camera over/under-exposed at the boxes.
# - The laser blind columns hold because build-grid skips blind scans (laser.model.
#   blind_fraction 0.95: a scan with >= 95 % max-range beams is counted as blind in the health
#   and not integrated). With blind_fraction 1.0 (every scan trusted) a blind scan frees its
#   beams up to clear_range (4 m), erases the laser's wall beside the door, and every
#   sonar+laser method collides there (the sonar drops out on that smooth wall and never
#   re-marks it); the two-grid filtered methods fail even in the "once" column, because the
#   sonar filter compares with the wiped laser map.
# - Single sensors fail where their fault or blind spot hits: the sonar at the doorway
#   (through the smooth wall), the laser at the low boxes, the camera under bad exposure (its
#   burnt-out and black frames are rejected, camera.brightness, exactly while it passes the
#   boxes, so it never sees them).
# - camera+sonar fails in the three doorway columns as it does without any fault (Table I's
#   doorway column, configs/paper-table1.yaml): not caused by the faults, and the laser-free
#   pair has no sensor that sees the wall beside the door reliably.
#
# Paths below are relative to this file.
name: robustness
output: ../out/robustness

inputs:
  situations:
    laser_blind_once:
      label: laser blind through the door, once
      log: ../out/fault_logs/doorway_laser_maxrange_once.mcap
      pattern: ../out/fault_logs/doorway_laser_maxrange_once.pattern.npz
      start: [3.0, 3.0]           # the doorway task of paper-table1.yaml: through the 1 m door
      goal: [3.0, 7.2]
    laser_blind_twice:
      label: laser blind through the door, both ways
      log: ../out/fault_logs/doorway_laser_maxrange.mcap
      pattern: ../out/fault_logs/doorway_laser_maxrange.pattern.npz
      start: [3.0, 3.0]
      goal: [3.0, 7.2]
    laser_dropout:
      label: laser topic dropped 20 s
      log: ../out/fault_logs/doorway_laser_dropout.mcap
      pattern: ../out/fault_logs/doorway_laser_dropout.pattern.npz
      start: [3.0, 3.0]
      goal: [3.0, 7.2]
    sonar_crosstalk:
      label: sonar crosstalk at the boxes
      log: ../out/fault_logs/low_obstacles_sonar_crosstalk.mcap
      pattern: ../out/fault_logs/low_obstacles_sonar_crosstalk.pattern.npz
      start: [0.8, 2.0]           # the low-obstacles task: along the row of the two low boxes
      goal: [5.2, 1.6]
    camera_exposure:
      label: camera over/under-exposed at the boxes
      log: ../out/fault_logs/low_obstacles_camera_exposure.mcap
      pattern: ../out/fault_logs/low_obstacles_camera_exposure.pattern.npz
      start: [0.8, 2.0]
      goal: [5.2, 1.6]
  calibration:
    # The simulator's true camera (the same camera in every world); Gaussian floor profile
    # from each log's first images.
    camera: ../sample_logs/low_obstacles.truth.yaml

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
  situations: [laser_blind_once, laser_blind_twice, laser_dropout, sonar_crosstalk, camera_exposure]
  methods:
    - {label: sonar, sensors: [sonar]}
    - {label: laser, sensors: [laser]}
    - {label: camera, sensors: [camera]}
    - {label: "sonar+laser, one grid and filtration", sensors: [sonar, laser], method: one-grid-filtered}
    - {label: "sonar+laser, two grids and filtration", sensors: [sonar, laser], method: two-grid-filtered}
    - {label: "sonar+laser, two grids and filtration, different accuracy", sensors: [sonar, laser], method: two-grid-filtered-acc}
    - {label: "camera+sonar, one grid", sensors: [camera, sonar], method: one-grid}
    - {label: "camera+sonar, two grids, different accuracy", sensors: [camera, sonar], method: two-grid-acc}
    - {label: "ours: occfuse-evidence, sonar+laser", sensors: [sonar, laser], method: occfuse-evidence}
    - {label: "ours: occfuse-evidence, sonar+laser+camera", sensors: [sonar, laser, camera], method: occfuse-evidence}
