# rsslam eval on an estimate with a NaN.
base: kitti
command: eval
write:
  est.tum: "0.0 0 0 0 0 0 0 1\n0.1 0 0 nan 0 0 0 1\n0.2 0 0 0.2 0 0 0 1\n"
  ref.tum: "0.0 0 0 0 0 0 0 1\n0.1 0 0 0.1 0 0 0 1\n0.2 0 0 0.2 0 0 0 1\n"
args: "--est {DATA}/est.tum --ref {DATA}/ref.tum --format tum"
expect: ["est.tum:2:", "nan"]
