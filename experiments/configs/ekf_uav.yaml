# Civera et al.'s EKF with 1-point RANSAC and the UAV seed paper's IMU
# prediction (eq. 4), on the simulated UAV flight at feature level: the
# settings of `rsslam bench ekf` (experiments/app/ekf_scenario.h), monocular,
# 0.5 px noise, 5% random mismatches (the search ellipse rejects them) and
# 10% near ones, 3-8 px off (only RANSAC can). ekf_uav_5pt.yaml changes only
# the rejection; ekf_uav.sweep.yaml compares 1-point, 5-point and none.
dataset:
  kind: sim
  path: experiments/worlds/uav_field.yaml
  sensor: mono
  sim:
    render: false
    features: {num_points: 30000, min_depth: 8, max_depth: 30, max_features_per_frame: 300,
               outlier_ratio: 0.05, near_outlier_ratio: 0.1, pixel_sigma: 0.5}
estimator:
  kind: ekf_1point
  ekf:
    motion_model: imu
    rejection: one_point
    # The scene's depth prior (14 m along the axis at 12 m of altitude, 95%
    # from 5 m to infinity) instead of Civera's indoor 0.1 +- 0.5.
    inverse_depth_rho0: 0.06
    inverse_depth_sigma: 0.07
    consider_immature_features: true
    initial_sigma_velocity: 0.01
    initial_sigma_angular_velocity: 0.01
seeds: {filter: 1}
output: {progress: false}
