# Real data: the KITTI odometry excerpts in ../shared/data (sequences 01 and
# 06, 51 frames each), through the ORB frontend. Run from the repository root.
dataset:
  kind: kitti
  path: ../shared/data/kitti_odometry
  sequence: "06"
  sensor: stereo
# The published rectification of 01 leaves a disparity offset of about
# 0.9 px (01's translation comes out 14% too long without it); the pass
# estimates it from the first 50 frames' images, no ground truth used
# (proposals/stereo_self_calibration.h; metrics.json "self_calibration").
# frames: 0 runs with the published calibration; a monocular run
# (dataset.sensor: mono) needs frames: 0 too, as kitti_mono_base.yaml sets.
self_calibration: {frames: 50}
estimator:
  kind: fastslam
  proposal: rs_stereo_3pt
  fastslam: {num_particles: 100, num_threads: 1}
output: {map_ply: false, progress: false}
