# A UAV flying over a textured field with scattered boxes: 6-DoF flight with
# hovering and banked turns, camera tilted down, stereo with IMU (EuRoC layout).
seed: 5
camera: {fx: 450, fy: 450, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 20}
stereo: {baseline: 0.2}
preset:
  name: field
  size: [120, 120, 4]
  objects: 40
  texture: {kind: mixed, scale: 1.5, texel_size: 0.06}
trajectory:
  profile: uav
  duration: 30
  altitude: 12
  speed: 3.0
  camera_tilt_deg: 60
imu:
  rate: 200
