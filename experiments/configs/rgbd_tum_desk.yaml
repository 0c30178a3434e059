# The RGB-D graph SLAM on real data: the TUM fr1/desk excerpt in
# ../shared/data (9 frames). For a full TUM download, point dataset.path at
# the sequence folder (the one holding rgb.txt, depth.txt, groundtruth.txt).
dataset:
  kind: tum_rgbd
  path: ../shared/data/tum_rgbd/rgbd_dataset_freiburg1_desk_head9
  sensor: rgbd
estimator:
  kind: rgbd_graph
output: {progress: false}
