# Every left image missing (an unpacked archive without images).
base: kitti
delete: [sequences/00/image_0]
expect: ["image_0"]
