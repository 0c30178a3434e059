# Munoz et al.'s RGB-D 6DoF graph SLAM (optical-flow gate, Shi-Tomasi + ORB,
# the five match filters, 3-point RANSAC egomotion, Ceres pose graph with
# loops found in the graph neighbourhood, voxel map) on the rendered room:
# two laps of a loop, so the second lap closes loops on the first. Its
# frontend is estimator.rgbd_graph.frontend (default: the paper's).
dataset:
  kind: sim
  path: experiments/worlds/room_loop_rgbd.yaml
  sensor: rgbd
estimator:
  kind: rgbd_graph
seeds: {filter: 1}
