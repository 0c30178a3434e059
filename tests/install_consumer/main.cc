#include <iostream>

#include "rsslam/core/se3.h"

int main() {
  const rsslam::SE3 T = rsslam::SE3::Exp(rsslam::Vector6d::Constant(0.1));
  const bool ok = (T * T.Inverse()).Log().norm() < 1e-12;
  std::cout << (ok ? "consumer ok" : "consumer FAILED") << "\n";
  return ok ? 0 : 1;
}
