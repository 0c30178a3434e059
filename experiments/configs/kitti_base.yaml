# Real data: the KITTI odometry excerpts in ../shared/data (sequences 01 and
# 06, 51 frames each), through the ORB frontend. Run from the repository root.
dataset:
  kind: kitti
  path: ../shared/data/kitti_odometry
  sequence: "06"
  sensor: stereo
estimator:
  kind: fastslam
  proposal: rs_stereo_3pt
  fastslam: {num_particles: 100, num_threads: 1}
output: {map_ply: false, progress: false}
