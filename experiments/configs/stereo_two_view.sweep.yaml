# The two-view maximum-likelihood refinement of rs_stereo_3pt's hypotheses
# (proposals/stereo_two_view.h) against the 3-point estimator's own forward
# refinement (stereo_two_view: false, the bits before session 19), both
# stereo RANSAC proposals on KITTI 01 and 06, 5 seeds (report the median).
#   rsslam sweep experiments/configs/stereo_two_view.sweep.yaml --out out/stereo_two_view -j 2
#   /usr/bin/python3 experiments/plots/plot_sweep.py out/stereo_two_view --x estimator.proposals.ransac.stereo_two_view --group dataset.sequence
base: kitti_base.yaml
grid:
  dataset.sequence: ["01", "06"]
  estimator.proposal: [rs_stereo_3pt, rs_stereo_3pt_single]
  estimator.proposals.ransac.stereo_two_view: [true, false]
  seeds.filter: [1, 2, 3, 4, 5]
