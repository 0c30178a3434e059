# Monocular proposals compared (RS-SLAM's 5-point RANSAC proposal, with and
# without its multiple hypotheses, against constant velocity and FastSLAM
# 2.0), same worlds, particle counts and seeds as the stereo sweep; errors
# after Sim(3) alignment (ate_sim3).
#   rsslam sweep experiments/configs/proposals_mono.sweep.yaml --out out/proposals_mono -j 2
base: proposals_base.yaml
config:
  dataset: {sensor: mono}
  estimator: {proposal: rs_mono_5pt}
grid:
  dataset.path: [experiments/worlds/street_erratic.yaml, experiments/worlds/street_smooth.yaml]
  estimator.proposal: [constant_velocity, fastslam2, rs_mono_5pt, rs_mono_5pt_single]
  estimator.fastslam.num_particles: [10, 50, 100, 500]
  seeds.filter: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
