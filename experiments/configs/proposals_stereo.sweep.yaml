# Stereo proposals compared: constant velocity, FastSLAM 2.0 and RS-SLAM's
# 3-point RANSAC proposal with and without its multiple hypotheses, on the
# erratic and the smooth street, N in {10, 50, 100, 500}, 10 filter seeds.
#   rsslam sweep experiments/configs/proposals_stereo.sweep.yaml --out out/proposals_stereo -j 2
#   /usr/bin/python3 experiments/plots/plot_sweep.py out/proposals_stereo --x estimator.fastslam.num_particles
base: proposals_base.yaml
grid:
  dataset.path: [experiments/worlds/street_erratic.yaml, experiments/worlds/street_smooth.yaml]
  estimator.proposal: [constant_velocity, fastslam2, rs_stereo_3pt, rs_stereo_3pt_single]
  estimator.fastslam.num_particles: [10, 50, 100, 500]
  seeds.filter: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
