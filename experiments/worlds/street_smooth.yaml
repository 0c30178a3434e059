# The street canyon of street_erratic.yaml driven smoothly (constant cruise,
# gentle curves): the case a constant-velocity motion model suits. Stereo,
# KITTI-like geometry, KITTI layout.
seed: 23
camera: {fx: 500, fy: 500, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 10}
stereo: {baseline: 0.54}
preset:
  name: street_canyon
  size: [200, 30, 12]
  texture: {kind: mixed, scale: 0.8, texel_size: 0.05}
trajectory:
  profile: smooth
  duration: 15
  speed: 4.0
  max_turn_rate: 0.05
  start: [-90, 0, 1.6]
  start_yaw_deg: 0
  seed: 2
