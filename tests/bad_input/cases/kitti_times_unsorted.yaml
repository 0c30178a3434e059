# Timestamps going backwards.
base: kitti
write: {sequences/00/times.txt: "0.0\n0.2\n0.1\n"}
expect: ["times.txt:3:", "increasing"]
