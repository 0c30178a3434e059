# The intact base: a 3-frame TUM RGB-D sequence (fr2 intrinsics, 640x480).
dataset: {kind: tum_rgbd, path: "{DATA}/rgbd_dataset_freiburg2_synthetic", sensor: rgbd}
estimator: {fastslam: {num_particles: 5}}
output: {progress: false}
