# The office robot's camera (the same as sensors.camera in configs/worlds/office.yaml), for
#   occfuse simulate --calibration-pattern configs/cameras/office.yaml -o pattern.png
rate: 5.0
width: 320
height: 240
fx: 260.0
fy: 260.0
mount: {x: 0.1, y: 0.0, z: 0.75}
pitch_deg: 30.0
distortion: {p1: 8.0e-7}
jpeg_quality: 90
