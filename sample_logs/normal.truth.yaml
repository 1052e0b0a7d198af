world: normal
seed: 0
duration_s: 48.28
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
reference_boxes: []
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
