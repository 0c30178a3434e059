# A NaN in the ground-truth poses.
base: kitti
write:
  poses/00.txt: "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 nan 0 1 0 0 0 0 1 0.1\n1 0 0 0 0 1 0 0 0 0 1 0.2\n"
expect: ["00.txt:2:", "nan"]
