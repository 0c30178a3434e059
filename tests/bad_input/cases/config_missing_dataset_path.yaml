# The dataset folder does not exist.
base: kitti
config: |
  dataset: {kind: kitti, path: "{DATA}/nowhere", sequence: "00", sensor: stereo}
expect: ["nowhere"]
