# A NaN in groundtruth.txt.
base: tum
write:
  rgbd_dataset_freiburg2_synthetic/groundtruth.txt: "100.0 0 0 0 0 0 0 1\n100.5 nan 0 0 0 0 0 1\n"
expect: ["groundtruth.txt:2:", "nan"]
