# The EKF of ekf_uav.yaml with 5-point RANSAC (the proposals' engine) as its
# outlier rejection instead of 1-point: the UAV seed paper's comparison.
include: ekf_uav.yaml
estimator: {ekf: {rejection: five_point}}
