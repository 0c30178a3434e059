# kitti_map_update_stereo.sweep.yaml's comparison, monocular (ate_sim3).
#   rsslam sweep experiments/configs/kitti_map_update_mono.sweep.yaml --out out/kitti_map_update_mono -j 2
base: kitti_mono_base.yaml
grid:
  dataset.sequence: ["01", "06"]
  estimator.proposal: [rs_mono_5pt, rs_mono_5pt_single]
  estimator.proposals.ransac.map_update: [false, true]
  seeds.filter: [1, 2, 3, 4, 5]
