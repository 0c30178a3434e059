# The KITTI excerpts, left camera only (monocular): kitti_base.yaml with what
# a monocular run needs. Errors after Sim(3) alignment (ate_sim3).
include: kitti_base.yaml
dataset: {sensor: mono}
self_calibration: {frames: 0}  # a stereo rig's; the left camera alone has none
# Keypoint noise at octave 0. The default, 1 px, is more than these images
# show: the stereo pass's RMS residual on them is 0.59 px (01) and 0.67 px
# (06), from the images alone. It is the noise of every proposal in the
# grid (weights, covariances). The monocular no-parallax test measures its
# own on each frame pair (about 0.4 px here; ransac.mono.measure_noise):
# before it did, 25 to 40 of 01's 50 frames were called pure rotation at
# 1 px (rs_mono_5pt ATE Sim3 median 4.74 m over 5 seeds; now 1.09 m at
# 1 px, 0.97 m at 0.6 px). Stereo at 0.6 px was mixed (01 better, 06
# worse), so kitti_base.yaml keeps 1 px.
frontend: {pixel_sigma: 0.6}
estimator: {proposal: rs_mono_5pt}
