# An include that is not there.
base: kitti
config: |
  include: base_that_is_not_here.yaml
  dataset: {kind: kitti, path: "{DATA}", sequence: "00", sensor: stereo}
expect: ["base_that_is_not_here.yaml"]
