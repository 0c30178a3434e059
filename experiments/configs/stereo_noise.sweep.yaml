# The stereo noise model (README, "Stereo noise model"): shared_keypoint (uR
# found from the left keypoint by the sub-pixel search, the disparity's own
# std disparity_sigma_px) against independent (1 px on each of uL, uR, v, the
# model before session 18), rs_stereo_3pt on KITTI 01 and 06, 5 seeds.
#   rsslam sweep experiments/configs/stereo_noise.sweep.yaml --out out/stereo_noise -j 2
#   /usr/bin/python3 experiments/plots/plot_sweep.py out/stereo_noise --x frontend.stereo.noise_model --group dataset.sequence
# The rendered street: stereo_noise_street.sweep.yaml.
base: kitti_base.yaml
grid:
  dataset.sequence: ["01", "06"]
  frontend.stereo.noise_model: [shared_keypoint, independent]
  seeds.filter: [1, 2, 3, 4, 5]
