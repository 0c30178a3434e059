# An RGB-D camera walking down a corridor with crates along its walls; depth
# noise grows with z^2 (Kinect model, camera.h DepthNoiseModel). TUM RGB-D layout.
seed: 3
camera: {fx: 525, fy: 525, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 30}
rgbd: {sigma_0: 0.001, k: 0.0012, min_depth: 0.3, max_depth: 8.0}
image_noise: {sigma: 1.5}
preset:
  name: corridor
  size: [30, 2.6, 2.8]
  objects: 16
  texture: {kind: mixed, scale: 0.35}
trajectory:
  profile: smooth
  duration: 12
  speed: 1.0
  max_turn_rate: 0.05
  start: [-13, 0, 1.4]
