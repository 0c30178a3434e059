# The UAV seed paper's comparison in the EKF: 1-point RANSAC (Civera et al.)
# against 5-point RANSAC and no RANSAC, on the same simulated flights (the
# noise seed changes the pixel noise and the mismatches; the filter seed
# RANSAC's samples).
#   rsslam sweep experiments/configs/ekf_uav.sweep.yaml --out out/ekf_uav -j 2
#   /usr/bin/python3 experiments/plots/plot_sweep.py out/ekf_uav --x estimator.ekf.rejection \
#     --group estimator.ekf.rejection --seed-axis seeds.noise --out out/ekf_uav.png
base: ekf_uav.yaml
grid:
  estimator.ekf.rejection: [one_point, five_point, none]
  seeds.noise: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
