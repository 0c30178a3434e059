# The stereo noise model on the demo's rendered street (a perfect rig, so no
# self-calibration), rs_stereo_3pt with 50 particles, 5 filter seeds; the
# KITTI half and what the models are: stereo_noise.sweep.yaml.
#   rsslam sweep experiments/configs/stereo_noise_street.sweep.yaml --out out/stereo_noise_street -j 2
base: demo_street_stereo.yaml
grid:
  frontend.stereo.noise_model: [shared_keypoint, independent]
  seeds.filter: [1, 2, 3, 4, 5]
