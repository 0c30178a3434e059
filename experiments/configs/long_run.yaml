# Memory over a long run (issue 12, item 6): FastSLAM with 100 particles on
# the feature-level room loop flown for 1000 s at 20 Hz, 20,000 frames. The
# loop revisits the same walls, so landmark deletion and the shared
# copy-on-write map must keep memory flat; timings.csv has rss_mb per frame.
#   rsslam run experiments/configs/long_run.yaml --out out/long_run
#   (then rss_mb of timings.csv at frames 5000, 10000, 20000)
dataset:
  kind: sim
  path: experiments/worlds/room_loop.yaml
  sensor: stereo
  sim:
    render: false
    duration: 1000
    features: {layout: room_walls, num_points: 6000, max_features_per_frame: 150,
               outlier_ratio: 0.05, pixel_sigma: 1.0}
estimator:
  kind: fastslam
  proposal: rs_stereo_3pt
  fastslam: {num_particles: 100, num_threads: 2}
seeds: {filter: 1}
output: {map_ply: false}
