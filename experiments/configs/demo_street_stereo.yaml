# The demo's stereo run: RS-SLAM with the 3-point RANSAC proposal (second
# RANSAC on) on the rendered street canyon, driven erratically. Paths are
# relative to the repository root, where the README's commands run.
dataset:
  kind: sim
  path: experiments/worlds/street_erratic.yaml
  sensor: stereo
estimator:
  kind: fastslam
  proposal: rs_stereo_3pt
  fastslam: {num_particles: 100, num_threads: 2}
seeds: {filter: 1}
