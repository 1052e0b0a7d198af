# A second building for generalising Table I (not in the paper): a 7 m x 5 m lab split by a
# partition into a workshop (left) and a store (right), joined by a 0.9 m door in the partition,
# so the door is crossed along x, not along y as in the office. Walls are smooth (specular for
# the sonar), the furniture matte. The store has two crates 20 cm high, below the laser's 30 cm
# scan plane. The robot and its sensors are the office's (office.yaml), so the office's
# calibration applies. The three situations extend this file and differ in the route only.
extends: office.yaml
name: lab
resolution: 0.05
bounds: [-0.5, -0.5, 7.5, 5.5]

walls:
  - points: [[0, 0], [7, 0], [7, 5], [0, 5]]
    closed: true
    height: 2.5
    thickness: 0.1
    colour: {rgb: [210, 214, 205]}
    surface: smooth
  # the partition at x = 4, with a 0.9 m door from y = 2.0 to 2.9
  - points: [[4, 0], [4, 2.0]]
    height: 2.5
    thickness: 0.1
    colour: {rgb: [210, 214, 205]}
    surface: smooth
  - points: [[4, 2.9], [4, 5]]
    height: 2.5
    thickness: 0.1
    colour: {rgb: [210, 214, 205]}
    surface: smooth

obstacles:
  # workshop: a tall shelf along the top wall, a workbench and a pillar
  - name: shelf
    polygon: [[0.6, 4.5], [2.2, 4.5], [2.2, 4.9], [0.6, 4.9]]
    height: 1.8
    colour: {rgb: [70, 80, 95]}
  - name: workbench
    polygon: [[2.6, 0.1], [3.9, 0.1], [3.9, 0.8], [2.6, 0.8]]
    height: 0.9
    colour: {rgb: [150, 110, 60]}
  - name: pillar
    polygon: [[1.6, 3.0], [1.9, 3.0], [1.9, 3.3], [1.6, 3.3]]
    height: 2.5
    colour: {rgb: [200, 200, 195]}
  # store: two crates 20 cm high, below the laser's scan plane, and a cabinet in a corner
  - name: crate_a
    polygon: [[5.0, 1.2], [5.5, 1.2], [5.5, 1.6], [5.0, 1.6]]
    height: 0.2
    colour: {rgb: [160, 120, 70]}
  - name: crate_b
    polygon: [[5.6, 3.2], [6.0, 3.2], [6.0, 3.7], [5.6, 3.7]]
    height: 0.2
    colour: {rgb: [160, 120, 70]}
  - name: cabinet
    polygon: [[6.3, 4.3], [6.9, 4.3], [6.9, 4.9], [6.3, 4.9]]
    height: 1.2
    colour: {rgb: [90, 70, 55]}

floor:
  colour: {rgb: [120, 120, 110]}   # grey linoleum
  texture: 8.0
  texture_scale: 0.02
  gradient: [-0.02, 0.02]
  exposure_jitter: 0.04
  shadows: true

robot:
  start: [1.0, 1.0, 0.0]
