# Stereo against monocular on the real KITTI excerpts (01 highway, 06 urban):
# every proposal that fits the sensor, 5 filter seeds (report the median).
#   rsslam sweep experiments/configs/kitti_stereo.sweep.yaml --out out/kitti_stereo -j 2
# Errors after SE(3) alignment (ate_se3); the monocular half is
# kitti_mono.sweep.yaml.
base: kitti_base.yaml
grid:
  dataset.sequence: ["01", "06"]
  estimator.proposal: [constant_velocity, fastslam2, rs_stereo_3pt, rs_stereo_3pt_single]
  seeds.filter: [1, 2, 3, 4, 5]
