// Proposals by name (issue 5, item 5; STYLE.md rule 2): configs say
// `proposal: rs_mono_5pt`, and CreateProposal makes it.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "rsslam/core/proposal.h"
#include "rsslam/proposals/imu_proposal.h"
#include "rsslam/proposals/motion_proposals.h"
#include "rsslam/proposals/ransac_proposals.h"

namespace rsslam {

enum class ProposalType {
  kConstantVelocity,
  kFastSlam2,
  kRsMono5pt,
  kRsMono5ptSingle,
  kRsStereo3pt,
  kRsStereo3ptSingle,
  kP3PMap,
  kImu,
};
// "constant_velocity", "fastslam2", "rs_mono_5pt", "rs_mono_5pt_single",
// "rs_stereo_3pt", "rs_stereo_3pt_single", "p3p_map", "imu".
const char* ToString(ProposalType type);
// Throws std::invalid_argument listing the known names.
ProposalType ProposalTypeFromString(const std::string& name);
std::vector<ProposalType> AllProposalTypes();
// The sensor a proposal needs: rs_mono_5pt* work on any sensor's bearings,
// rs_stereo_3pt* need stereo (or RGB-D) 3D points.
bool ProposalNeeds3d(ProposalType type);

struct ProposalOptions {
  ConstantVelocityOptions constant_velocity;
  FastSlam2Options fastslam2;
  RansacProposalOptions ransac;  // rs_* and p3p_map (multi_hypothesis is set by the name)
  ImuProposalOptions imu;
  bool IsValid(std::string* error) const;
};

// Throws std::invalid_argument with IsValid's message for bad options.
std::unique_ptr<Proposal> CreateProposal(ProposalType type, const ProposalOptions& options);

}  // namespace rsslam
