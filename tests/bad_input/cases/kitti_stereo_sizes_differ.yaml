# The right image of frame 0 at another size than the left: found when the
# frame is loaded, so the run has started (its manifest says failed).
base: kitti
image: {sequences/00/image_1/000000.png: [20, 15]}
expect: ["000000.png", "40x30"]
fails_before_start: false
