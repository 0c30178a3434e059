# depth.txt lists an image that is not there.
base: tum
delete: [rgbd_dataset_freiburg2_synthetic/depth/100.14.png]
expect: ["100.14.png"]
