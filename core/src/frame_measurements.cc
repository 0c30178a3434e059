#include "rsslam/core/frame_measurements.h"

#include <stdexcept>

namespace rsslam {

const char* ToString(SensorKind kind) {
  switch (kind) {
    case SensorKind::kMono: return "mono";
    case SensorKind::kStereo: return "stereo";
    case SensorKind::kRgbd: return "rgbd";
  }
  return "unknown";
}

SensorKind SensorKindFromString(const std::string& name) {
  for (SensorKind k : {SensorKind::kMono, SensorKind::kStereo, SensorKind::kRgbd}) {
    if (name == ToString(k)) return k;
  }
  throw std::invalid_argument("unknown sensor '" + name + "' (known: mono, stereo, rgbd)");
}

double StageTimings::Get(const std::string& stage) const {
  for (const auto& [name, value] : ms) {
    if (name == stage) return value;
  }
  return 0.0;
}

}  // namespace rsslam
