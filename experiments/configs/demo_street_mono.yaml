# The demo's monocular run: the same street, left camera only, RS-SLAM with
# the 5-point RANSAC proposal. Evaluated after Sim(3) alignment (metrics.json
# ate_sim3), since a monocular map has no metric scale.
include: demo_street_stereo.yaml
dataset: {sensor: mono}
estimator: {proposal: rs_mono_5pt}
