# A misspelt key: the message names it and lists the valid ones.
base: kitti
config: |
  dataset: {kind: kitti, path: "{DATA}", sequence: "00", sensor: stereo}
  estimator: {propsal: rs_stereo_3pt}
expect: ["propsal", "proposal", "fastslam"]
