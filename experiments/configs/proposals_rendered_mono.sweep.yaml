# The monocular half of proposals_rendered_stereo.sweep.yaml: the same
# rendered street, left camera only, errors after Sim(3) alignment:
#   rsslam sweep experiments/configs/proposals_rendered_mono.sweep.yaml --out out/proposals_rendered_mono -j 2
#   /usr/bin/python3 experiments/plots/plot_sweep.py out/proposals_rendered_mono --x estimator.fastslam.num_particles --metric ate_sim3.rmse --percent-of-path
base: demo_street_mono.yaml
config:
  estimator: {fastslam: {num_threads: 1}}
  output: {map_ply: false, progress: false}
grid:
  estimator.proposal: [constant_velocity, fastslam2, rs_mono_5pt, rs_mono_5pt_single]
  estimator.fastslam.num_particles: [50]
  seeds.filter: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
