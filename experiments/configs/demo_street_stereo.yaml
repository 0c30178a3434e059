# The demo's stereo run: RS-SLAM with the 3-point RANSAC proposal (second
# RANSAC on) on the rendered street canyon, driven erratically. Paths are
# relative to the repository root, where the README's commands run.
dataset:
  kind: sim
  path: experiments/worlds/street_erratic.yaml
  sensor: stereo
# 500 ORB features and 50 particles keep the two demo runs within a few
# minutes on a 2-core machine.
frontend:
  features: {num_features: 500}
estimator:
  kind: fastslam
  proposal: rs_stereo_3pt
  fastslam: {num_particles: 50, num_threads: 2}
seeds: {filter: 1}
