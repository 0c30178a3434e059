# A projection matrix with 11 values.
base: kitti
write:
  sequences/00/calib.txt: "P0: 50 0 20 0 0 50 15 0 0 0 1\nP1: 50 0 20 -25 0 50 15 0 0 0 1 0\n"
expect: ["calib.txt:1:", "P0"]
