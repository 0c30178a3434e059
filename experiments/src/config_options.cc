#include "rsslam/experiments/config_options.h"

namespace rsslam {

void BindResamplingOptions(Binder& b, ResamplingOptions* o) {
  b.Enum("scheme", &o->scheme, ToString, ResamplingSchemeFromString,
         {ResamplingScheme::kMultinomial, ResamplingScheme::kStratified,
          ResamplingScheme::kSystematic, ResamplingScheme::kResidual});
  b.Field("ess_threshold", &o->ess_threshold, "resample when ESS / N falls below this, (0, 1]");
  b.CheckValid(o);
}

void BindFastSlamOptions(Binder& b, FastSlamOptions* o) {
  b.Field("num_particles", &o->num_particles);
  b.Field("num_threads", &o->num_threads, "particle updates in parallel; results do not change");
  b.Enum("weighting", &o->weighting, ToString, WeightingFromString,
         {Weighting::kLikelihood, Weighting::kImportance},
         "likelihood: RS-SLAM's w *= p(z|x); importance: w *= p(z|x) p(x) / q(x)");
  b.Section("resampling", &o->resampling, BindResamplingOptions);
  b.Field("gate_chi2_1dof", &o->gate_chi2_1dof, "robust likelihood cap, mono second views (epipolar)");
  b.Field("gate_chi2_2dof", &o->gate_chi2_2dof, "robust likelihood cap, mono");
  b.Field("gate_chi2_3dof", &o->gate_chi2_3dof, "robust likelihood cap, stereo / RGB-D");
  b.Field("deletion_min_predicted", &o->deletion_min_predicted);
  b.Field("deletion_min_ratio", &o->deletion_min_ratio,
          "delete a landmark observed in fewer of its predictions than this");
  b.Field("active_window", &o->active_window, "frames a landmark counts as recently seen");
  b.Field("defer_map_writes", &o->defer_map_writes,
          "after a resampling, write only the resampled particles' maps; results do not change");
  b.Field("share_state_work", &o->share_state_work,
          "resampled copies share the work on their common state; results do not change");
  b.Field("inverse_depth_rho0", &o->inverse_depth_rho0, "1/m, mono initial inverse depth");
  b.Field("inverse_depth_sigma", &o->inverse_depth_sigma, "1/m");
  b.Field("linearity_threshold", &o->linearity_threshold,
          "inverse depth to XYZ below this linearity index (Civera et al.)");
  b.Field("iterated_first_update", &o->iterated_first_update,
          "mono: a landmark's second view sets its depth by an iterated EKF from the two rays");
  b.Field("epipolar_second_view", &o->epipolar_second_view,
          "mono: a landmark's second view weighs the particle by its epipolar distance alone");
  b.Field("far_points_inverse_depth", &o->far_points_inverse_depth,
          "stereo / RGB-D points at or above linearity_threshold start in inverse depth");
  b.Field("motion_sigma_translation", &o->motion_sigma_translation, "m/s, importance prior");
  b.Field("motion_sigma_rotation", &o->motion_sigma_rotation, "rad/s, importance prior");
  b.CheckValid(o);
}

void BindEkfSlamOptions(Binder& b, EkfSlamOptions* o) {
  b.Enum("motion_model", &o->motion_model, ToString, EkfMotionModelFromString,
         {EkfMotionModel::kConstantVelocity, EkfMotionModel::kImu},
         "prediction: constant velocity, or the IMU samples (UAV seed paper eq. 4)");
  b.Field("sigma_linear_acceleration", &o->sigma_linear_acceleration, "m/s^2, constant velocity");
  b.Field("sigma_angular_acceleration", &o->sigma_angular_acceleration,
          "rad/s^2, constant velocity");
  b.Field("accel_noise_density", &o->accel_noise_density, "m/s^2/sqrt(Hz), IMU");
  b.Field("gyro_noise_density", &o->gyro_noise_density, "rad/s/sqrt(Hz), IMU");
  b.Field("initial_sigma_position", &o->initial_sigma_position, "m; 0: the first camera is the world");
  b.Field("initial_sigma_orientation", &o->initial_sigma_orientation, "rad");
  b.Field("initial_sigma_velocity", &o->initial_sigma_velocity, "m/s");
  b.Field("initial_sigma_angular_velocity", &o->initial_sigma_angular_velocity, "rad/s");
  b.Field("pixel_sigma", &o->pixel_sigma, "px; 0: the frontend's");
  b.Field("search_probability", &o->search_probability, "active search ellipse");
  b.Field("rescue", &o->rescue, "rescue high-innovation inliers (Civera 2010 Algorithm 1)");
  b.Field("rescue_probability", &o->rescue_probability);
  b.Field("second_order_inverse_depth", &o->second_order_inverse_depth,
          "add the inverse-depth features' second-order term to their noise");
  b.Field("consider_immature_features", &o->consider_immature_features,
          "consider (Schmidt) update for features of unknown depth");
  b.Field("mature_sigma_rho_ratio", &o->mature_sigma_rho_ratio);
  b.Field("target_visible_features", &o->target_visible_features);
  b.Field("max_new_features_per_frame", &o->max_new_features_per_frame, "0: no limit");
  b.Field("init_grid_cols", &o->init_grid_cols);
  b.Field("init_grid_rows", &o->init_grid_rows);
  b.Field("border_px", &o->border_px);
  b.Field("inverse_depth_rho0", &o->inverse_depth_rho0, "1/m");
  b.Field("inverse_depth_sigma", &o->inverse_depth_sigma, "1/m");
  b.Field("linearity_threshold", &o->linearity_threshold, "inverse depth to XYZ below this");
  b.Field("feature_depth_sigma_ratio", &o->feature_depth_sigma_ratio,
          "> 0: features with a depth (RGB-D) start there with this relative std");
  b.Field("deletion_min_predicted", &o->deletion_min_predicted);
  b.Field("deletion_min_ratio", &o->deletion_min_ratio);
  b.Field("delete_out_of_view", &o->delete_out_of_view,
          "keep only the features in view (bounded cost; false: SLAM map)");
  b.CheckValid(o);
}

void BindOnePointRansacOptions(Binder& b, OnePointRansacOptions* o) {
  b.Field("threshold_px", &o->threshold_px, "support threshold, px");
  b.Field("confidence", &o->confidence);
  b.Field("max_hypotheses", &o->max_hypotheses);
  b.Field("min_hypotheses", &o->min_hypotheses);
  b.CheckValid(o);
}

void BindPoseGraphOptions(Binder& b, PoseGraphOptions* o) {
  b.Field("max_iterations", &o->max_iterations, "Levenberg-Marquardt iterations a stage");
  b.Field("loop_loss_scale", &o->loop_loss_scale, "Cauchy scale of loop edges, sigma; <= 0: L2");
  b.Field("odometry_loss_scale", &o->odometry_loss_scale, "the same for odometry edges");
  b.Field("graduated_stages", &o->graduated_stages, "graduated non-convexity stages");
  b.Field("graduated_factor", &o->graduated_factor);
  b.Field("function_tolerance", &o->function_tolerance);
  b.Field("num_threads", &o->num_threads, "Ceres threads; 1 keeps results bit-identical");
  b.CheckValid(o);
}

void BindVoxelMapOptions(Binder& b, VoxelMapOptions* o) {
  b.Field("voxel_size", &o->voxel_size, "m");
  b.Field("max_voxels", &o->max_voxels, "memory bound");
  b.CheckValid(o);
}

void BindConstantVelocityOptions(Binder& b, ConstantVelocityOptions* o) {
  b.Field("sigma_accel_linear", &o->sigma_accel_linear, "m/s^2");
  b.Field("sigma_accel_angular", &o->sigma_accel_angular, "rad/s^2");
  b.CheckValid(o);
}

void BindPoseUpdateOptions(Binder& b, PoseUpdateOptions* o) {
  b.Field("iterations", &o->iterations, "Gauss-Newton iterations");
  b.Field("gate_chi2_2dof", &o->gate_chi2_2dof, "measurements beyond this squared distance are left out, mono");
  b.Field("gate_chi2_3dof", &o->gate_chi2_3dof, "the same, stereo / RGB-D");
  b.Field("gate_chi2_1dof", &o->gate_chi2_1dof, "the same, epipolar terms (epipolar_first_sightings)");
  b.Field("min_measurements", &o->min_measurements, "fewer: sample the prior");
  b.Field("epipolar_first_sightings", &o->epipolar_first_sightings,
          "mono landmarks seen once count by their distance to the epipolar line (1 dof); off by default");
  b.CheckValid(o);
}

void BindFastSlam2Options(Binder& b, FastSlam2Options* o) {
  b.Section("prior", &o->prior, BindConstantVelocityOptions);
  BindPoseUpdateOptions(b, o);
  b.CheckValid(o);
}

// The RANSAC loop's seed is not bound: the proposals draw it from the filter
// seed and the step, so that runs are reproducible and frames independent.
void BindRansacOptions(Binder& b, RansacOptions* o) {
  b.Field("threshold_px", &o->threshold_px, "inlier threshold, px");
  b.Field("confidence", &o->confidence, "p of the adaptive iteration count");
  b.Field("min_iterations", &o->min_iterations);
  b.Field("max_iterations", &o->max_iterations);
  b.Field("local_optimization", &o->local_optimization, "LO-RANSAC refinement of each new best");
  b.Field("bounded_scoring", &o->bounded_scoring,
          "stop scoring a model that cannot be kept; changes only the time");
  b.Field("min_num_data", &o->min_num_data);
  b.Field("min_inlier_ratio", &o->min_inlier_ratio);
  b.Field("min_inliers", &o->min_inliers, "fewer: no model; -1: twice the minimal sample");
  b.Field("max_hypotheses", &o->max_hypotheses, "distinct hypotheses kept for the proposal");
  b.Field("min_rotation_diff_deg", &o->min_rotation_diff_deg);
  b.Field("min_translation_diff", &o->min_translation_diff, "deg (relative pose) or m (6-dof)");
  b.Field("min_relative_support", &o->min_relative_support);
  b.Field("second_ransac", &o->second_ransac, "RS-SLAM's second RANSAC in the best consensus set");
  b.Field("second_iterations", &o->second_iterations);
  b.Field("refine_iterations", &o->refine_iterations, "Levenberg-Marquardt iterations");
  b.Field("refine_top", &o->refine_top,
          "0: refine every kept hypothesis; k: screen them, refine and keep the k best "
          "(needs second_ransac: false)");
  b.Field("screen_inliers", &o->screen_inliers, "inliers a screening refinement uses at most");
  b.Field("screen_iterations", &o->screen_iterations, "refinement steps of a screening");
  b.Field("sigma_px", &o->sigma_px,
          "image noise for covariances and weights, px; the FastSLAM proposals (rs_*, p3p_map) "
          "use frontend.pixel_sigma instead");
  b.Enum("weighting", &o->weighting, ToString, MixtureWeightingFromString,
         {MixtureWeighting::kInlierCount, MixtureWeighting::kScoreSoftmax});
  b.Field("softmax_temperature", &o->softmax_temperature);
  b.CheckValid(o);
}

void BindRelativePoseEngineOptions(Binder& b, RelativePoseEngineOptions* o) {
  b.Section("ransac", &o->ransac, BindRansacOptions);
  b.Enum("solver", &o->solver, ToString, FivePointSolverFromString,
         {FivePointSolver::kStewenius, FivePointSolver::kNister, FivePointSolver::kNisterSturm});
  b.Field("check_cheirality", &o->check_cheirality);
  b.Field("min_parallax_deg", &o->min_parallax_deg,
          "deg; median below this and 90th percentile below min_parallax_p90_deg: rotation-only");
  b.Field("min_parallax_p90_deg", &o->min_parallax_p90_deg, "deg; see min_parallax_deg");
  b.Field("min_parallax_sigmas", &o->min_parallax_sigmas,
          "raises min_parallax_deg to this many noise sigmas (angle sigma / f)");
  b.Field("min_parallax_p90_sigmas", &o->min_parallax_p90_sigmas,
          "raises min_parallax_p90_deg to this many noise sigmas");
  b.Field("measure_noise", &o->measure_noise,
          "sigma from the pair's essential-matrix inliers (robust Sampson spread), not ransac.sigma_px");
  b.Field("rotation_support_ratio", &o->rotation_support_ratio);
  b.CheckValid(o);
}

void BindMonocularScaleOptions(Binder& b, MonocularScaleOptions* o) {
  b.Field("initial_baseline", &o->initial_baseline, "m, |t| between the first two frames");
  b.Field("min_points", &o->min_points);
  b.Field("max_relative_depth_sigma", &o->max_relative_depth_sigma);
  b.Field("sigma_angle", &o->sigma_angle);
  b.Field("min_relative_sigma", &o->min_relative_sigma);
  b.Field("fallback_relative_sigma", &o->fallback_relative_sigma);
  b.Field("max_weight_ratio", &o->max_weight_ratio,
          "no point weighs more than this times the median point (bounded influence)");
  b.CheckValid(o);
}

void BindStereoTwoViewOptions(Binder& b, StereoTwoViewOptions* o) {
  b.Field("max_iterations", &o->max_iterations, "Levenberg-Marquardt iterations");
  b.Field("huber_px", &o->huber_px, "whitened residual norm above which a point is down-weighted");
}

void BindRansacProposalOptions(Binder& b, RansacProposalOptions* o) {
  b.Section("mono", &o->mono, BindRelativePoseEngineOptions, "5-point engine (rs_mono_5pt*)");
  b.Section("stereo", &o->stereo, BindRansacOptions, "3-point engine (rs_stereo_3pt*)");
  b.Field("stereo_two_view", &o->stereo_two_view,
          "rs_stereo_3pt*: the hypotheses the mixture uses refined by the two-view maximum "
          "likelihood (points as parameters); false: the 3-point estimator's forward refinement");
  b.Section("two_view", &o->two_view, BindStereoTwoViewOptions, "stereo_two_view's refinement");
  b.Section("p3p", &o->p3p, BindRansacOptions, "per-particle P3P against its map (p3p_map)");
  b.Section("scale", &o->scale, BindMonocularScaleOptions, "monocular scale");
  b.Field("covariance_scale", &o->covariance_scale);
  b.Field("min_sigma_translation", &o->min_sigma_translation, "m");
  b.Field("min_sigma_rotation", &o->min_sigma_rotation, "rad");
  b.Field("min_correspondences", &o->min_correspondences);
  b.Section("fallback", &o->fallback, BindConstantVelocityOptions,
            "motion model when RANSAC has no model");
  b.Field("degenerate_inflation", &o->degenerate_inflation);
  b.Field("pure_rotation_gric", &o->pure_rotation_gric,
          "the proposal's rotation-only re-check also needs Torr's GRIC to prefer the rotation");
  b.Field("standstill_rotation_deg", &o->standstill_rotation_deg);
  b.Field("standstill_sigma_translation", &o->standstill_sigma_translation, "m per frame");
  b.Field("init_min_parallax_sigmas", &o->init_min_parallax_sigmas,
          "rs_mono_5pt*: the first baseline waits for a frame pair whose median parallax "
          "reaches this many pixel_sigma, holding the frames before; 0: the first pair with parallax");
  b.Field("p3p_max_relative_depth_sigma", &o->p3p_max_relative_depth_sigma);
  b.Field("map_update", &o->map_update,
          "rs_mono_5pt* / rs_stereo_3pt*: the hypotheses' mixture updated by the particle's "
          "landmarks (FastSLAM 2.0) before the pose is drawn");
  b.Section("pose_update", &o->pose_update, BindPoseUpdateOptions,
            "map_update's FastSLAM 2.0 update (as fastslam2's)");
  b.CheckValid(o);
}

void BindImuProposalOptions(Binder& b, ImuProposalOptions* o) {
  b.Field("sigma_accel", &o->sigma_accel, "m/s^2, n_a");
  b.Field("sigma_gyro", &o->sigma_gyro, "rad/s, n_w");
  b.Field("sigma_velocity", &o->sigma_velocity, "m/s");
  b.Section("fallback", &o->fallback, BindConstantVelocityOptions, "frames without IMU samples");
  b.CheckValid(o);
}

void BindProposalOptions(Binder& b, ProposalOptions* o) {
  b.Section("constant_velocity", &o->constant_velocity, BindConstantVelocityOptions);
  b.Section("fastslam2", &o->fastslam2, BindFastSlam2Options);
  b.Section("ransac", &o->ransac, BindRansacProposalOptions,
            "rs_* and p3p_map; _single sets multi_hypothesis: false");
  b.Section("imu", &o->imu, BindImuProposalOptions);
  b.CheckValid(o);
}

void BindFivePointRejectionOptions(Binder& b, FivePointRejectionOptions* o) {
  b.Field("threshold_px", &o->threshold_px, "Sampson distance, px");
  b.Field("confidence", &o->confidence);
  b.Field("max_iterations", &o->max_iterations);
  b.Field("local_optimization", &o->local_optimization);
  b.Enum("solver", &o->solver, ToString, FivePointSolverFromString,
         {FivePointSolver::kStewenius, FivePointSolver::kNister, FivePointSolver::kNisterSturm});
  b.Field("min_parallax_deg", &o->min_parallax_deg,
          "median parallax below this (90th percentile below 1.8x): rotation-only");
  b.CheckValid(o);
}

void BindFeatureOptions(Binder& b, FeatureOptions* o) {
  b.Enum("type", &o->type, ToString, FeatureTypeFromString,
         {FeatureType::kOrb, FeatureType::kSift, FeatureType::kShiTomasi});
  b.Field("num_features", &o->num_features, "kept after bucketing, at most");
  b.Field("grid_cols", &o->grid_cols);
  b.Field("grid_rows", &o->grid_rows);
  b.Field("oversample", &o->oversample);
  b.Field("orb_levels", &o->orb_levels);
  b.Field("orb_scale_factor", &o->orb_scale_factor);
  b.Field("orb_fast_threshold", &o->orb_fast_threshold);
  b.Field("shi_tomasi_quality", &o->shi_tomasi_quality);
  b.Field("shi_tomasi_min_distance", &o->shi_tomasi_min_distance, "px");
  b.Field("shi_tomasi_block_size", &o->shi_tomasi_block_size, "px");
  b.Field("sift_contrast_threshold", &o->sift_contrast_threshold);
  b.CheckValid(o);
}

void BindIndexOptions(Binder& b, IndexOptions* o) {
  b.Enum("type", &o->type, ToString, IndexTypeFromString,
         {IndexType::kAuto, IndexType::kLsh, IndexType::kKdTree, IndexType::kLinear},
         "FLANN index; auto: LSH for binary, KD-tree for float descriptors");
  b.Field("lsh_tables", &o->lsh_tables);
  b.Field("lsh_key_size", &o->lsh_key_size);
  b.Field("lsh_multi_probe", &o->lsh_multi_probe);
  b.Field("kdtree_trees", &o->kdtree_trees);
  b.Field("checks", &o->checks, "leaves visited per query (KD-tree)");
  b.CheckValid(o);
}

void BindMatcherOptions(Binder& b, MatcherOptions* o) {
  b.Section("index", &o->index, BindIndexOptions);
  b.Field("ratio", &o->ratio, "Lowe's ratio test");
  b.Field("max_binary_distance", &o->max_binary_distance, "Hamming bits");
  b.Field("max_float_distance", &o->max_float_distance, "L2; 0 = no limit");
  b.CheckValid(o);
}

void BindMatchFilterOptions(Binder& b, MatchFilterOptions* o) {
  b.Field("intersection", &o->intersection);
  b.Field("intersection_margin_px", &o->intersection_margin_px);
  b.Field("unicity", &o->unicity);
  b.Field("bijective", &o->bijective);
  b.Field("directionality", &o->directionality);
  b.Field("directionality_k_sigma", &o->directionality_k_sigma);
  b.Field("directionality_max_iterations", &o->directionality_max_iterations);
  b.Field("directionality_min_flow_px", &o->directionality_min_flow_px);
  b.Field("directionality_min_matches", &o->directionality_min_matches);
  b.Field("directionality_min_sigma_deg", &o->directionality_min_sigma_deg);
  b.Field("dispersion", &o->dispersion);
  b.Field("dispersion_min_px", &o->dispersion_min_px);
  b.CheckValid(o);
}

void BindReassociationOptions(Binder& b, ReassociationOptions* o) {
  b.Field("search_radius_px", &o->search_radius_px);
  b.Field("max_binary_distance", &o->max_binary_distance);
  b.Field("max_float_distance", &o->max_float_distance);
  b.Field("ratio", &o->ratio);
  b.CheckValid(o);
}

void BindTrackerOptions(Binder& b, TrackerOptions* o) {
  b.Section("matcher", &o->matcher, BindMatcherOptions);
  b.Section("filters", &o->filters, BindMatchFilterOptions, "Munoz et al.'s match filters");
  b.Field("max_flow_px", &o->max_flow_px, "largest image motion of a match; 0 = no limit");
  b.Field("max_missed_frames", &o->max_missed_frames);
  b.Field("lost_memory_frames", &o->lost_memory_frames);
  b.Section("reassociation", &o->reassociation, BindReassociationOptions);
  b.CheckValid(o);
}

void BindOpticalFlowGateOptions(Binder& b, OpticalFlowGateOptions* o) {
  b.Field("enabled", &o->enabled, "skip frames with little image motion (Munoz et al.)");
  b.Field("min_median_motion_px", &o->min_median_motion_px);
  b.Field("max_corners", &o->max_corners);
  b.Field("corner_quality", &o->corner_quality);
  b.Field("corner_min_distance_px", &o->corner_min_distance_px);
  b.Field("window_px", &o->window_px, "LK window side");
  b.Field("pyramid_levels", &o->pyramid_levels);
  b.Field("min_tracked", &o->min_tracked);
  b.Field("max_forward_backward_px", &o->max_forward_backward_px);
  b.CheckValid(o);
}

void BindStereoMatcherOptions(Binder& b, StereoMatcherOptions* o) {
  b.Field("max_row_offset_px", &o->max_row_offset_px);
  b.Field("min_disparity_px", &o->min_disparity_px);
  b.Field("max_disparity_px", &o->max_disparity_px);
  b.Field("max_binary_distance", &o->max_binary_distance);
  b.Field("max_float_distance", &o->max_float_distance);
  b.Field("ratio", &o->ratio);
  b.Field("subpixel", &o->subpixel);
  b.Field("patch_radius_px", &o->patch_radius_px);
  b.Field("search_radius_px", &o->search_radius_px);
  b.Field("pixel_sigma_px", &o->pixel_sigma_px);
  b.Field("octave_scale_factor", &o->octave_scale_factor);
  b.Enum("noise_model", &o->noise_model, ToString, StereoNoiseModelFromString,
         {StereoNoiseModel::kSharedKeypoint, StereoNoiseModel::kIndependent},
         "how the errors of (uL, uR, v) relate: shared_keypoint (uR found from the left keypoint "
         "by the sub-pixel search) or independent (two keypoints)");
  b.Field("disparity_sigma_px", &o->disparity_sigma_px,
          "std of the sub-pixel disparity, px (noise_model shared_keypoint)");
  b.Field("disparity_offset_px", &o->disparity_offset_px,
          "added to every disparity (cx_right - cx_left); self_calibration.frames estimates it");
  b.CheckValid(o);
}

void BindDepthLookupOptions(Binder& b, DepthLookupOptions* o) {
  b.Field("neighbourhood_radius_px", &o->neighbourhood_radius_px);
  b.Field("max_relative_spread", &o->max_relative_spread);
  b.Field("spread_sigmas", &o->spread_sigmas);
  b.Field("min_valid_fraction", &o->min_valid_fraction);
  b.CheckValid(o);
}

void BindFrontendOptions(Binder& b, FrontendOptions* o) {
  b.Section("features", &o->features, BindFeatureOptions);
  b.Section("tracker", &o->tracker, BindTrackerOptions);
  b.Section("gate", &o->gate, BindOpticalFlowGateOptions, "optical-flow frame gating");
  b.Section("stereo", &o->stereo, BindStereoMatcherOptions);
  b.Section("depth", &o->depth, BindDepthLookupOptions, "RGB-D depth lookup");
  b.Field("pixel_sigma", &o->pixel_sigma, "px, keypoint noise at octave 0");
  b.Field("parallel_right_image", &o->parallel_right_image,
          "stereo: right image's features on a second thread (same features)");
}

void BindFeatureSimOptions(Binder& b, FeatureSimOptions* o) {
  b.Field("num_points", &o->num_points);
  b.Enum("layout", &o->layout, ToString, PointLayoutFromString,
         {PointLayout::kFrustum, PointLayout::kBox, PointLayout::kRoomWalls,
          PointLayout::kCorridor});
  b.Field("box_margin", &o->box_margin, "m, box / room_walls");
  b.Field("corridor_half_width", &o->corridor_half_width, "m");
  b.Field("corridor_half_height", &o->corridor_half_height, "m");
  b.Field("min_depth", &o->min_depth, "m");
  b.Field("max_depth", &o->max_depth, "m");
  b.Field("min_disparity_px", &o->min_disparity_px);
  b.Field("pixel_sigma", &o->pixel_sigma, "px");
  b.Field("outlier_ratio", &o->outlier_ratio);
  b.Enum("outlier_kind", &o->outlier_kind, ToString, OutlierKindFromString,
         {OutlierKind::kMismatch, OutlierKind::kFreshTrack});
  b.Field("near_outlier_ratio", &o->near_outlier_ratio,
          "features moved a few px, track kept: mismatches only RANSAC rejects");
  b.Field("near_outlier_min_px", &o->near_outlier_min_px);
  b.Field("near_outlier_max_px", &o->near_outlier_max_px);
  b.Field("max_features_per_frame", &o->max_features_per_frame, "0 = no limit");
}

void BindDatabaseOptions(Binder& b, DatabaseOptions* o) {
  b.Field("use_direct_index", &o->use_direct_index);
  b.Field("direct_index_level", &o->direct_index_level, "node level of the direct index");
  b.CheckValid(o);
}

void BindLoopDetectorOptions(Binder& b, LoopDetectorOptions* o) {
  b.Section("database", &o->database, BindDatabaseOptions);
  b.Field("exclude_recent", &o->exclude_recent, "frames before the query that cannot be loops");
  b.Field("max_results", &o->max_results);
  b.Field("min_normalised_score", &o->min_normalised_score, "alpha of DBoW2");
  b.Field("min_normaliser", &o->min_normaliser);
  b.Field("island_gap", &o->island_gap);
  b.Field("min_consistent_frames", &o->min_consistent_frames, "temporal consistency");
  b.Field("max_hamming", &o->max_hamming, "bits");
  b.Field("max_l2", &o->max_l2);
  b.Field("ratio", &o->ratio);
  b.Field("geometric_check", &o->geometric_check);
  b.Field("min_inliers", &o->min_inliers);
  b.Field("min_inlier_ratio", &o->min_inlier_ratio);
  b.Section("ransac", &o->ransac, BindRansacOptions, "geometric verification");
  b.CheckValid(o);
}

void BindDepthAlignmentOptions(Binder& b, DepthAlignmentOptions* o) {
  b.Field("stride_px", &o->stride_px);
  b.Field("normal_radius", &o->normal_radius);
  b.Field("dense_weight", &o->dense_weight);
  b.Field("source_step", &o->source_step);
  b.Field("max_iterations", &o->max_iterations);
  b.Field("max_distance_m", &o->max_distance_m);
  b.Field("max_normal_angle_deg", &o->max_normal_angle_deg);
  b.Field("max_relative_jump", &o->max_relative_jump);
  b.Field("huber_k", &o->huber_k);
  b.Field("min_depth_m", &o->min_depth_m);
  b.Field("max_depth_m", &o->max_depth_m);
  b.Field("min_associations", &o->min_associations);
  b.Field("max_correction_m", &o->max_correction_m);
  b.Field("max_correction_deg", &o->max_correction_deg);
  b.Field("convergence_m", &o->convergence_m);
  b.Field("convergence_rad", &o->convergence_rad);
  b.CheckValid(o);
}

void BindRgbdGraphSlamOptions(Binder& b, RgbdGraphSlamOptions* o) {
  b.Section("frontend", &o->frontend, BindFrontendOptions,
            "its own frontend (default: Munoz et al.'s; the top-level frontend is not used)");
  b.Field("subpixel_window_px", &o->subpixel_window_px, "0: off");
  b.Section("ransac", &o->ransac, BindRansacOptions, "3-point egomotion");
  b.Field("virtual_baseline_m", &o->virtual_baseline_m, "<= 0: from the depth noise model");
  b.Field("min_correspondences", &o->min_correspondences);
  b.Field("min_inliers", &o->min_inliers);
  b.Field("min_inlier_ratio", &o->min_inlier_ratio);
  b.Field("max_translation_m", &o->max_translation_m, "frame to frame, beyond: failed");
  b.Field("max_rotation_deg", &o->max_rotation_deg);
  b.Field("information_scale", &o->information_scale);
  b.Field("dense_refinement", &o->dense_refinement, "point-to-plane ICP on the depth images");
  b.Section("dense", &o->dense, BindDepthAlignmentOptions);
  b.Field("dense_keep_nodes", &o->dense_keep_nodes);
  b.Field("dense_keyframe_every", &o->dense_keyframe_every);
  b.Field("neighbourhood_loops", &o->neighbourhood_loops, "loops near the current pose (paper)");
  b.Field("neighbourhood_radius_m", &o->neighbourhood_radius_m);
  b.Field("neighbourhood_max_angle_deg", &o->neighbourhood_max_angle_deg);
  b.Field("neighbourhood_min_separation", &o->neighbourhood_min_separation);
  b.Field("loop_separation", &o->loop_separation, "nodes; from here on an edge is a loop");
  b.Field("local_candidates", &o->local_candidates);
  b.Field("loop_candidates", &o->loop_candidates);
  b.Field("neighbourhood_every", &o->neighbourhood_every);
  b.Field("loop_min_inliers", &o->loop_min_inliers);
  b.Field("loop_min_inlier_ratio", &o->loop_min_inlier_ratio);
  b.Field("loop_max_hamming", &o->loop_max_hamming);
  b.Field("loop_ratio", &o->loop_ratio);
  b.Field("vocabulary_loops", &o->vocabulary_loops, "needs estimator.rgbd_graph.vocabulary");
  b.Section("loop_detector", &o->loop_detector, BindLoopDetectorOptions);
  b.Section("pose_graph", &o->pose_graph, BindPoseGraphOptions);
  b.Field("optimize_interval", &o->optimize_interval, "nodes between optimisations at most");
  b.Field("background_optimization", &o->background_optimization);
  b.Field("background_apply_after", &o->background_apply_after);
  b.Field("max_consecutive_failures", &o->max_consecutive_failures, "then re-anchor");
  b.Field("reanchor_information", &o->reanchor_information);
  b.Field("build_map", &o->build_map, "voxel map (map.ply)");
  b.Section("map", &o->map, BindVoxelMapOptions);
  b.Field("map_pixel_stride", &o->map_pixel_stride);
  b.Field("map_every_nodes", &o->map_every_nodes);
  b.Field("map_max_depth_m", &o->map_max_depth_m);
  b.CheckValid(o);
}

}  // namespace rsslam
