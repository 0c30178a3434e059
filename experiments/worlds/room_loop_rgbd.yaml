# An RGB-D camera (Kinect-like: 525 px focal, depth noise growing with z^2)
# flying two laps of a closed loop around a textured room with crates along
# its walls: the second lap revisits the first, so loop closure can undo the
# odometry's drift (issue 9, Munoz et al.'s RGB-D SLAM). TUM RGB-D layout.
seed: 21
camera: {fx: 525, fy: 525, cx: 319.5, cy: 239.5, width: 640, height: 480, rate: 15}
rgbd: {sigma_0: 0.001, k: 0.0012, min_depth: 0.4, max_depth: 6.0}
image_noise: {sigma: 2.0, blur: 0.6, exposure_change: 0.02}
preset:
  name: room
  size: [8, 6, 3]
  objects: 14
  texture: {kind: mixed, scale: 0.4, contrast: 1.0}
trajectory:
  profile: loop
  duration: 20
  radius: 1.6
  speed: 1.0
  start: [0, -1.6, 1.4]
  start_yaw_deg: 0
