# A PNG cut short (a partial download): the run stops at that frame and names
# the file; the frames before it stay written.
base: kitti
truncate: {sequences/00/image_0/000001.png: 60}
expect: ["000001.png"]
fails_before_start: false
