# Issue 5's erratic comparison on rendered images: the demo's street
# (render -> ORB -> FastSLAM, 151 frames at 640x480, 50 particles), the
# stereo proposals over 10 filter seeds. `rsslam bench proposals` is the
# feature-level half. ATE in % of the path (summary.csv has path_length):
#   rsslam sweep experiments/configs/proposals_rendered_stereo.sweep.yaml --out out/proposals_rendered_stereo -j 2
#   /usr/bin/python3 experiments/plots/plot_sweep.py out/proposals_rendered_stereo --x estimator.fastslam.num_particles --percent-of-path
base: demo_street_stereo.yaml
config:
  estimator: {fastslam: {num_threads: 1}}
  output: {map_ply: false, progress: false}
grid:
  estimator.proposal: [constant_velocity, fastslam2, rs_stereo_3pt, rs_stereo_3pt_single]
  estimator.fastslam.num_particles: [50]
  seeds.filter: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
