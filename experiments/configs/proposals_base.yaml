# Base of the proposal comparison (issue 10, item 5; RS-SLAM paper sec. V):
# the simulator's street, feature level (known associations, 10% mismatched
# outliers, 1 px noise), so only the proposal and the particle count differ
# between runs.
dataset:
  kind: sim
  path: experiments/worlds/street_erratic.yaml
  sensor: stereo
  sim:
    render: false
    features: {layout: corridor, num_points: 6000, max_depth: 40, max_features_per_frame: 150,
               outlier_ratio: 0.1, pixel_sigma: 1.0}
estimator:
  kind: fastslam
  proposal: rs_stereo_3pt
  fastslam: {num_particles: 100, num_threads: 1}
output: {map_ply: false, progress: false}
