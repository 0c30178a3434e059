# The RANSAC proposals with and without map_update (the hypotheses' mixture
# updated by each particle's own landmarks, FastSLAM 2.0 style, before the
# pose is drawn; ransac_proposals.h), stereo, KITTI 01 and 06, 5 seeds.
#   rsslam sweep experiments/configs/kitti_map_update_stereo.sweep.yaml --out out/kitti_map_update_stereo -j 2
# The monocular half: kitti_map_update_mono.sweep.yaml.
base: kitti_base.yaml
grid:
  dataset.sequence: ["01", "06"]
  estimator.proposal: [rs_stereo_3pt, rs_stereo_3pt_single]
  estimator.proposals.ransac.map_update: [false, true]
  seeds.filter: [1, 2, 3, 4, 5]
