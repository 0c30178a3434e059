# The intact base: a 3-frame stereo KITTI sequence 00 of 40x30 images.
dataset: {kind: kitti, path: "{DATA}", sequence: "00", sensor: stereo}
estimator: {fastslam: {num_particles: 5}}
output: {progress: false}
