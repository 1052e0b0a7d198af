world: calib_ground
seed: 0
duration_s: 24.0
robot:
  radius: 0.2
sensors:
  laser:
    rate: 10.0
    mount:
      x: 0.1
      y: 0.0
      z: 0.3
      yaw: 0.0
    fov_deg: 180.0
    step_deg: 1.0
    min_range: 0.05
    max_range: 8.0
    noise: 0.01
    max_reading: inf
    topic: /scan
    frame_id: laser
  sonar:
    rate: 5.0
    count: 16
    ring_radius: 0.2
    height: 0.2
    first_angle_deg: 0.0
    beam_width_deg: 27.0
    min_range: 0.15
    max_range: 10.7
    noise: 0.01
    rays: 15
    crosstalk: 0.0
    topic: /sonar
  camera:
    rate: 5.0
    width: 320
    height: 240
    fx: 260.0
    fy: 260.0
    cx: null
    cy: null
    mount:
      x: 0.1
      y: 0.0
      z: 0.75
      yaw: 0.0
    pitch_deg: 30.0
    distortion:
      uc: null
      vc: null
      p1: 8.0e-07
      p2: 0.0
      p3: 0.0
    jpeg_quality: 90
    topic: /camera/image/compressed
    info_topic: /camera/camera_info
    frame_id: camera
  pose:
    rate: 20.0
    odom_rate: 20.0
    odom_drift:
    - 0.02
    - 0.01
    topic: /pose
    odom_topic: /odom
reference_boxes:
- name: ref_01
  polygon:
  - - 2.0
    - 0.7
  - - 2.3
    - 0.7
  - - 2.3
    - 1.0
  - - 2.0
    - 1.0
  present:
  - 0.0
  - 2.0
- name: ref_02
  polygon:
  - - 2.0
    - 1.1
  - - 2.3
    - 1.1
  - - 2.3
    - 1.4
  - - 2.0
    - 1.4
  present:
  - 2.0
  - 4.0
- name: ref_03
  polygon:
  - - 2.5
    - 0.4
  - - 2.8
    - 0.4
  - - 2.8
    - 0.7
  - - 2.5
    - 0.7
  present:
  - 4.0
  - 6.0
- name: ref_04
  polygon:
  - - 2.5
    - 0.9
  - - 2.8
    - 0.9
  - - 2.8
    - 1.2
  - - 2.5
    - 1.2
  present:
  - 6.0
  - 8.0
- name: ref_05
  polygon:
  - - 2.5
    - 1.4
  - - 2.8
    - 1.4
  - - 2.8
    - 1.7
  - - 2.5
    - 1.7
  present:
  - 8.0
  - 10.0
- name: ref_06
  polygon:
  - - 3.1
    - 0.2
  - - 3.4
    - 0.2
  - - 3.4
    - 0.5
  - - 3.1
    - 0.5
  present:
  - 10.0
  - 12.0
- name: ref_07
  polygon:
  - - 3.1
    - 0.85
  - - 3.4
    - 0.85
  - - 3.4
    - 1.15
  - - 3.1
    - 1.15
  present:
  - 12.0
  - 14.0
- name: ref_08
  polygon:
  - - 3.1
    - 1.5
  - - 3.4
    - 1.5
  - - 3.4
    - 1.8
  - - 3.1
    - 1.8
  present:
  - 14.0
  - 16.0
- name: ref_09
  polygon:
  - - 3.8
    - 0.1
  - - 4.1
    - 0.1
  - - 4.1
    - 0.4
  - - 3.8
    - 0.4
  present:
  - 16.0
  - 18.0
- name: ref_10
  polygon:
  - - 3.8
    - 0.85
  - - 4.1
    - 0.85
  - - 4.1
    - 1.15
  - - 3.8
    - 1.15
  present:
  - 18.0
  - 20.0
- name: ref_11
  polygon:
  - - 3.8
    - 1.6
  - - 4.1
    - 1.6
  - - 4.1
    - 1.9
  - - 3.8
    - 1.9
  present:
  - 20.0
  - 22.0
- name: ref_12
  polygon:
  - - 4.6
    - 0.85
  - - 4.9
    - 0.85
  - - 4.9
    - 1.15
  - - 4.6
    - 1.15
  present:
  - 22.0
  - 24.0
camera:
  width: 320
  height: 240
  fx: 260.0
  fy: 260.0
  cx: 159.5
  cy: 119.5
  uc: 159.5
  vc: 119.5
  p1: 8.0e-07
  p2: 0.0
  p3: 0.0
  mount:
    x: 0.1
    y: 0.0
    z: 0.75
    yaw: 0.0
  pitch_deg: 30.0
  pitch: 0.5235987755982988
  plumb_bob:
  - -0.05406550063323404
  - 0.008631018845605755
  - 0.0
  - 0.0
  - -0.001460144347318835
  paper:
    delta_u: 0.0
    delta_v: -150.11106998930268
    X: -0.8660254037844386
    Y: -259.99999999999994
    xcam: 0.0
    ycam: -0.3330127018922193
    alpha: 0.0
    omega_offset: -1.5707963267948966
