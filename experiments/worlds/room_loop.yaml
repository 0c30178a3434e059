# A textured room with crates along the walls and a stereo camera flying a
# closed loop around its middle (revisits its start: loop closure). With the
# IMU section the default output is the EuRoC layout; --format kitti gives
# KITTI stereo.
seed: 11
camera: {fx: 450, fy: 450, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 20}
stereo: {baseline: 0.11}
image_noise: {sigma: 1.0, blur: 0.0, exposure_change: 0.0}
preset:
  name: room
  size: [8, 6, 3]
  objects: 14
  texture: {kind: mixed, scale: 0.4, contrast: 1.0}
trajectory:
  profile: loop
  duration: 30
  radius: 1.7
  speed: 0.8
  start: [0, -1.7, 1.4]
  start_yaw_deg: 0
imu:
  rate: 200
