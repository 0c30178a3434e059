# The UAV seed paper's comparison in the EKF: 1-point RANSAC (Civera et al.)
# against 5-point RANSAC and no RANSAC, on the same simulated flights: the
# simulation seed draws a new flight (and so new frames, noise and
# mismatches). The world file's own flight (seed 0) is an easy one: ATE ~3 cm
# against 2-50 cm (median 9) for these.
#   rsslam sweep experiments/configs/ekf_uav.sweep.yaml --out out/ekf_uav -j 2
#   /usr/bin/python3 experiments/plots/plot_sweep.py out/ekf_uav --x estimator.ekf.rejection \
#     --group estimator.ekf.rejection --seed-axis seeds.simulation --out out/ekf_uav.png
base: ekf_uav.yaml
grid:
  estimator.ekf.rejection: [one_point, five_point, none]
  seeds.simulation: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
