# A word where a number belongs.
base: kitti
config: |
  dataset: {kind: kitti, path: "{DATA}", sequence: "00", sensor: stereo}
  estimator: {fastslam: {num_particles: many}}
expect: ["num_particles", "many"]
