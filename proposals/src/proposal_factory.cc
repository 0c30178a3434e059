#include "rsslam/proposals/proposal_factory.h"

#include <stdexcept>

namespace rsslam {

const char* ToString(ProposalType type) {
  switch (type) {
    case ProposalType::kConstantVelocity: return "constant_velocity";
    case ProposalType::kFastSlam2: return "fastslam2";
    case ProposalType::kRsMono5pt: return "rs_mono_5pt";
    case ProposalType::kRsMono5ptSingle: return "rs_mono_5pt_single";
    case ProposalType::kRsStereo3pt: return "rs_stereo_3pt";
    case ProposalType::kRsStereo3ptSingle: return "rs_stereo_3pt_single";
    case ProposalType::kP3PMap: return "p3p_map";
    case ProposalType::kImu: return "imu";
  }
  return "?";
}

std::vector<ProposalType> AllProposalTypes() {
  return {ProposalType::kConstantVelocity, ProposalType::kFastSlam2,
          ProposalType::kRsMono5pt,        ProposalType::kRsMono5ptSingle,
          ProposalType::kRsStereo3pt,      ProposalType::kRsStereo3ptSingle,
          ProposalType::kP3PMap,           ProposalType::kImu};
}

ProposalType ProposalTypeFromString(const std::string& name) {
  std::string known;
  for (ProposalType t : AllProposalTypes()) {
    if (name == ToString(t)) return t;
    known += (known.empty() ? "" : ", ") + std::string(ToString(t));
  }
  throw std::invalid_argument("unknown proposal '" + name + "' (known: " + known + ")");
}

bool ProposalNeeds3d(ProposalType type) {
  return type == ProposalType::kRsStereo3pt || type == ProposalType::kRsStereo3ptSingle;
}

bool ProposalOptions::IsValid(std::string* error) const {
  return constant_velocity.IsValid(error) && fastslam2.IsValid(error) && ransac.IsValid(error) &&
         imu.IsValid(error);
}

std::unique_ptr<Proposal> CreateProposal(ProposalType type, const ProposalOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("ProposalOptions: " + error);
  RansacProposalOptions ransac = options.ransac;
  switch (type) {
    case ProposalType::kConstantVelocity:
      return std::make_unique<ConstantVelocityProposal>(options.constant_velocity);
    case ProposalType::kFastSlam2:
      return std::make_unique<FastSlam2Proposal>(options.fastslam2);
    case ProposalType::kRsMono5pt:
    case ProposalType::kRsMono5ptSingle:
      ransac.multi_hypothesis = type == ProposalType::kRsMono5pt;
      return std::make_unique<RsMono5ptProposal>(ransac);
    case ProposalType::kRsStereo3pt:
    case ProposalType::kRsStereo3ptSingle:
      ransac.multi_hypothesis = type == ProposalType::kRsStereo3pt;
      return std::make_unique<RsStereo3ptProposal>(ransac);
    case ProposalType::kP3PMap:
      return std::make_unique<P3PMapProposal>(ransac);
    case ProposalType::kImu:
      return std::make_unique<ImuProposal>(options.imu);
  }
  throw std::invalid_argument("unknown proposal type");
}

}  // namespace rsslam
