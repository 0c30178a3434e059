# A proposal that does not exist: the message lists those that do.
base: kitti
config: |
  dataset: {kind: kitti, path: "{DATA}", sequence: "00", sensor: stereo}
  estimator: {proposal: rs_magic}
expect: ["rs_magic", "rs_stereo_3pt", "constant_velocity"]
