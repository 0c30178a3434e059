# rgb.txt with the filename before the timestamp.
base: tum
write:
  rgbd_dataset_freiburg2_synthetic/rgb.txt: "# color images\nrgb/100.10.png 100.10\nrgb/100.13.png 100.13\nrgb/100.16.png 100.16\n"
expect: ["rgb.txt:2:", "timestamp"]
