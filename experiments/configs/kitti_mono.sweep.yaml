# Monocular half of the KITTI comparison (left camera only), errors after
# Sim(3) alignment (ate_sim3); the settings are kitti_mono_base.yaml's.
#   rsslam sweep experiments/configs/kitti_mono.sweep.yaml --out out/kitti_mono -j 2
base: kitti_mono_base.yaml
grid:
  dataset.sequence: ["01", "06"]
  estimator.proposal: [constant_velocity, fastslam2, rs_mono_5pt, rs_mono_5pt_single]
  seeds.filter: [1, 2, 3, 4, 5]
