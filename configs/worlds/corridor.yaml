# A third building for generalising Table I (not in the paper): a 10 m long, 2 m
# wide corridor (y 0..2) with two rooms off its upper side, a meeting room (x 0..5.5) and a
# store (x 5.5..10), each entered by a 0.9 m opening in the corridor wall. Across the corridor
# stands a fire partition at 59 degrees to the corridor axis (31 degrees off square) with a
# 1.0 m door in its middle (door centre (6.6, 1.0)), so the route crosses a door obliquely.
# Meeting room: a round table (16-gon, r 0.55 m), a tall long cabinet along the left wall, a
# smooth metal radiator (0.6 m high) along the outer wall. Store: a desk, a shelf, and two low
# crates of other sizes/heights than the office's and lab's: a flat 0.3 x 0.8 m tray 12 cm high
# and a 0.4 x 0.4 m crate 25 cm high, both below the laser's 30 cm scan plane.
# Robot and sensors are the office's (office.yaml), so the office's calibration applies.
extends: office.yaml
name: corridor
resolution: 0.05
bounds: [-0.5, -0.5, 10.5, 6.5]

walls:
  - points: [[0, 0], [10, 0], [10, 6], [0, 6]]
    closed: true
    height: 2.5
    thickness: 0.1
    colour: {rgb: [215, 210, 196]}
    surface: smooth
  # upper corridor wall, openings to the meeting room (x 4.2..5.1) and the store (x 8.0..8.9)
  - points: [[0, 2], [4.2, 2]]
    height: 2.5
    thickness: 0.1
    colour: {rgb: [215, 210, 196]}
    surface: smooth
  - points: [[5.1, 2], [8.0, 2]]
    height: 2.5
    thickness: 0.1
    colour: {rgb: [215, 210, 196]}
    surface: smooth
  - points: [[8.9, 2], [10, 2]]
    height: 2.5
    thickness: 0.1
    colour: {rgb: [215, 210, 196]}
    surface: smooth
  # wall between the rooms
  - points: [[5.5, 2], [5.5, 6]]
    height: 2.5
    thickness: 0.1
    colour: {rgb: [215, 210, 196]}
    surface: smooth
  # oblique fire partition across the corridor, (6.0, 0) to (7.2, 2.0), 1.0 m door in the middle
  - points: [[6.0, 0.0], [6.343, 0.571]]
    height: 2.5
    thickness: 0.1
    colour: {rgb: [200, 190, 170]}
    surface: smooth
  - points: [[6.857, 1.429], [7.2, 2.0]]
    height: 2.5
    thickness: 0.1
    colour: {rgb: [200, 190, 170]}
    surface: smooth

obstacles:
  # meeting room
  - name: round_table
    polygon: [[3.45, 4.0], [3.408, 4.21], [3.289, 4.389], [3.11, 4.508], [2.9, 4.55], [2.69, 4.508], [2.511, 4.389], [2.392, 4.21], [2.35, 4.0], [2.392, 3.79], [2.511, 3.611], [2.69, 3.492], [2.9, 3.45], [3.11, 3.492], [3.289, 3.611], [3.408, 3.79]]
    height: 0.75
    colour: {rgb: [150, 95, 60]}
  - name: long_cabinet
    polygon: [[0.05, 2.6], [0.5, 2.6], [0.5, 5.4], [0.05, 5.4]]
    height: 1.9
    colour: {rgb: [60, 70, 85]}
  - name: radiator
    polygon: [[2.0, 5.8], [3.6, 5.8], [3.6, 5.9], [2.0, 5.9]]
    height: 0.6
    colour: {rgb: [235, 235, 230]}
    surface: smooth
  # store
  - name: desk
    polygon: [[5.6, 5.3], [6.8, 5.3], [6.8, 5.95], [5.6, 5.95]]
    height: 0.75
    colour: {rgb: [170, 120, 70]}
  - name: shelf
    polygon: [[9.5, 2.1], [9.95, 2.1], [9.95, 3.1], [9.5, 3.1]]
    height: 1.8
    colour: {rgb: [70, 80, 95]}
  - name: low_tray
    polygon: [[7.1, 3.6], [7.4, 3.6], [7.4, 4.4], [7.1, 4.4]]
    height: 0.12
    colour: {rgb: [50, 90, 170]}
  - name: low_crate
    polygon: [[8.1, 3.8], [8.5, 3.8], [8.5, 4.2], [8.1, 4.2]]
    height: 0.25
    colour: {rgb: [170, 60, 50]}

floor:
  colour: {rgb: [150, 138, 112]}   # beige vinyl
  texture: 9.0
  texture_scale: 0.02
  gradient: [0.015, 0.02]
  exposure_jitter: 0.04
  shadows: true

robot:
  start: [1.0, 1.0, 0.0]
