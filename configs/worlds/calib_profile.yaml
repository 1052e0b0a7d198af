# Training run for the camera's colour profiles (Section II-C): the robot drives around the lower
# room, with brighter and darker lighting than the sample situations and an extra obstacle whose
# colour is close to the floor's, so that the learned histogram profile has something to learn
# that the Gaussian floor-colour profile cannot.
extends: office.yaml
name: calib_profile
floor:
  gradient: [0.05, 0.04]
  exposure_jitter: 0.12
obstacles:
  - name: low_box_a
    polygon: [[1.5, 1.8], [2.0, 1.8], [2.0, 2.2], [1.5, 2.2]]
    height: 0.15
    colour: {rgb: [185, 130, 75]}
  - name: low_box_b
    polygon: [[3.8, 1.4], [4.2, 1.4], [4.2, 1.8], [3.8, 1.8]]
    height: 0.15
    colour: {rgb: [185, 130, 75]}
  - name: floor_coloured_crate
    polygon: [[4.6, 3.0], [5.2, 3.0], [5.2, 3.5], [4.6, 3.5]]
    height: 0.4
    colour: {rgb: [80, 100, 140]}
robot:
  start: [0.8, 0.8, 0.0]
  waypoints: [[3.2, 0.8], [5.3, 1.2], [5.4, 2.4], [3.4, 3.0], [1.0, 3.3], [0.9, 1.4], [3.0, 1.2]]
