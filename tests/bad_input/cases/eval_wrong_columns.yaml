# rsslam eval on a TUM file with 7 columns (the quaternion's w lost).
base: kitti
command: eval
write:
  est.tum: "0.0 0 0 0 0 0 0\n0.1 0 0 0.1 0 0 0\n"
  ref.tum: "0.0 0 0 0 0 0 0 1\n0.1 0 0 0.1 0 0 0 1\n"
args: "--est {DATA}/est.tum --ref {DATA}/ref.tum --format tum"
expect: ["est.tum:1:", "8 columns"]
