# The paper's setting (Section V-A, Fig. 12): two office rooms connected by a door, two boxes in
# the lower room that are too low for the laser. The three sample situations extend this file
# and differ only in where the robot drives. Units: metres, degrees where a key says _deg.
name: office
resolution: 0.05            # pattern grid cell, m
bounds: [-0.5, -0.5, 6.5, 9.5]

walls:
  # outer walls: smooth painted plaster (specular for sonar at oblique incidence)
  - points: [[0, 0], [6, 0], [6, 9], [0, 9]]
    closed: true
    height: 2.5
    thickness: 0.1
    colour: {rgb: [222, 216, 200]}
    surface: smooth
  # the wall between the rooms, with a 1.0 m door from x = 2.5 to 3.5
  - points: [[0, 4.5], [2.5, 4.5]]
    height: 2.5
    thickness: 0.1
    colour: {rgb: [222, 216, 200]}
    surface: smooth
  - points: [[3.5, 4.5], [6, 4.5]]
    height: 2.5
    thickness: 0.1
    colour: {rgb: [222, 216, 200]}
    surface: smooth

obstacles:
  # upper room: a cabinet and a desk, tall enough for every sensor
  - name: cabinet
    polygon: [[0.1, 6.0], [0.7, 6.0], [0.7, 6.6], [0.1, 6.6]]
    height: 1.2
    colour: {rgb: [90, 70, 55]}
  - name: desk
    polygon: [[4.3, 8.2], [5.9, 8.2], [5.9, 8.9], [4.3, 8.9]]
    height: 0.75
    colour: {rgb: [170, 120, 70]}
  # lower room: two cardboard boxes, 15 cm high, below the laser's 30 cm scan plane
  - name: low_box_a
    polygon: [[1.5, 1.8], [2.0, 1.8], [2.0, 2.2], [1.5, 2.2]]
    height: 0.15
    colour: {rgb: [185, 130, 75]}
  - name: low_box_b
    polygon: [[3.8, 1.4], [4.2, 1.4], [4.2, 1.8], [3.8, 1.8]]
    height: 0.15
    colour: {rgb: [185, 130, 75]}

floor:
  colour: {rgb: [95, 108, 135]}   # blue-grey carpet
  texture: 10.0
  texture_scale: 0.02
  gradient: [0.02, -0.03]
  exposure_jitter: 0.04
  shadows: true

robot:
  start: [1.0, 1.0, 0.0]
  radius: 0.2               # the paper's robot: 4 cells of 10 cm across
  speed: 0.3
  max_turn_rate: 0.8

sensors:
  laser:
    rate: 10.0
    mount: {x: 0.1, y: 0.0, z: 0.3}
    fov_deg: 180.0
    step_deg: 1.0
    max_range: 8.0
    noise: 0.01
  sonar:
    rate: 5.0
    count: 16
    ring_radius: 0.2
    height: 0.2
    beam_width_deg: 27.0
    min_range: 0.15
    max_range: 10.7
    noise: 0.01
  camera:
    rate: 5.0
    width: 320
    height: 240
    fx: 260.0
    fy: 260.0
    mount: {x: 0.1, y: 0.0, z: 0.75}
    pitch_deg: 30.0
    distortion: {p1: 8.0e-7}      # barrel: the paper's eq. 1-3 in the undistorting direction
    jpeg_quality: 90
  pose:
    rate: 20.0
    odom_rate: 20.0
    odom_drift: [0.02, 0.01]
