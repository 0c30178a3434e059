# The demo's monocular run with map_update: the 5-point hypotheses' mixture
# is updated by each particle's own landmarks before the pose is drawn
# (FastSLAM 2.0 with the RANSAC mixture as its prior; ransac_proposals.h).
# Without it the monocular scale drifts about tenfold over the street.
include: demo_street_mono.yaml
estimator: {proposals: {ransac: {map_update: true}}}
