// Bind functions for the libraries' Options structs (config_schema.h), so an
// experiment config can set every field by name:
//
//   frontend:  {features: {type: orb, num_features: 1000, ...}, tracker: {...},
//               gate: {...}, stereo: {...}, depth: {...}, pixel_sigma: 1}
//   estimator: {kind: fastslam, proposal: rs_stereo_3pt,
//               fastslam: {num_particles: 100, resampling: {...}, ...},
//               proposals: {ransac: {stereo: {threshold_px: 1, ...}, ...}, ...}}
//
// Fields the run fills in from elsewhere are not bound: the frontend's sensor
// (dataset.sensor), the filter seed (seeds.filter), the IMU's gravity and
// camera mounting (the dataset's calibration).
#pragma once

#include "rsslam/core/ekf_slam.h"
#include "rsslam/core/fastslam.h"
#include "rsslam/core/pose_graph.h"
#include "rsslam/core/resampling.h"
#include "rsslam/core/voxel_map.h"
#include "rsslam/experiments/config_schema.h"
#include "rsslam/experiments/rgbd_graph_slam.h"
#include "rsslam/frontends/frontend.h"
#include "rsslam/frontends/sim/feature_simulator.h"
#include "rsslam/proposals/ekf_five_point.h"
#include "rsslam/proposals/proposal_factory.h"
#include "rsslam/vocab/loop_detector.h"

namespace rsslam {

// core/
void BindResamplingOptions(Binder& b, ResamplingOptions* o);
void BindFastSlamOptions(Binder& b, FastSlamOptions* o);
// The IMU's gravity and camera mounting are not bound (the dataset's).
void BindEkfSlamOptions(Binder& b, EkfSlamOptions* o);
void BindOnePointRansacOptions(Binder& b, OnePointRansacOptions* o);
void BindPoseGraphOptions(Binder& b, PoseGraphOptions* o);
void BindVoxelMapOptions(Binder& b, VoxelMapOptions* o);

// proposals/
void BindConstantVelocityOptions(Binder& b, ConstantVelocityOptions* o);
void BindPoseUpdateOptions(Binder& b, PoseUpdateOptions* o);
void BindFastSlam2Options(Binder& b, FastSlam2Options* o);
void BindRansacOptions(Binder& b, RansacOptions* o);
void BindRelativePoseEngineOptions(Binder& b, RelativePoseEngineOptions* o);
void BindMonocularScaleOptions(Binder& b, MonocularScaleOptions* o);
void BindRansacProposalOptions(Binder& b, RansacProposalOptions* o);
void BindImuProposalOptions(Binder& b, ImuProposalOptions* o);
void BindProposalOptions(Binder& b, ProposalOptions* o);
void BindFivePointRejectionOptions(Binder& b, FivePointRejectionOptions* o);

// frontends/
void BindFeatureOptions(Binder& b, FeatureOptions* o);
void BindIndexOptions(Binder& b, IndexOptions* o);
void BindMatcherOptions(Binder& b, MatcherOptions* o);
void BindMatchFilterOptions(Binder& b, MatchFilterOptions* o);
void BindReassociationOptions(Binder& b, ReassociationOptions* o);
void BindTrackerOptions(Binder& b, TrackerOptions* o);
void BindOpticalFlowGateOptions(Binder& b, OpticalFlowGateOptions* o);
void BindStereoMatcherOptions(Binder& b, StereoMatcherOptions* o);
void BindDepthLookupOptions(Binder& b, DepthLookupOptions* o);
void BindFrontendOptions(Binder& b, FrontendOptions* o);
// The feature-level simulator's measurement options (its sensor, camera and
// seed come from the world file and seeds.noise).
void BindFeatureSimOptions(Binder& b, FeatureSimOptions* o);

// vocab/
void BindDatabaseOptions(Binder& b, DatabaseOptions* o);
void BindLoopDetectorOptions(Binder& b, LoopDetectorOptions* o);

// experiments/: the RGB-D graph SLAM, its frontend included.
void BindDepthAlignmentOptions(Binder& b, DepthAlignmentOptions* o);
void BindRgbdGraphSlamOptions(Binder& b, RgbdGraphSlamOptions* o);

}  // namespace rsslam
