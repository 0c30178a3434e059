# The 100-run sweep of issue 10's performance target (under 10 minutes with
# -j 2): every stereo proposal on both KITTI excerpts, 10 filter seeds.
#   rsslam sweep experiments/configs/kitti_stereo_100.sweep.yaml --out out/kitti_stereo_100 -j 2
# The self-calibration pass runs once a sequence (the sweep's cache folder).
base: kitti_base.yaml
grid:
  dataset.sequence: ["01", "06"]
  estimator.proposal: [constant_velocity, fastslam2, rs_stereo_3pt, rs_stereo_3pt_single, p3p_map]
  seeds.filter: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
