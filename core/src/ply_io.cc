#include "rsslam/core/ply_io.h"

#include <fstream>

#include "rsslam/core/errors.h"

namespace rsslam {

void WritePointsPly(const std::vector<std::pair<Eigen::Vector3d, int>>& points,
                    const std::string& count_name, const std::string& path) {
  std::ofstream out(path);
  if (!out) throw InputError(path, 0, "cannot open the PLY file for writing");
  out << "ply\nformat ascii 1.0\nelement vertex " << points.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nproperty int " << count_name
      << "\nend_header\n";
  out.precision(9);
  for (const auto& [p, count] : points)
    out << p.x() << ' ' << p.y() << ' ' << p.z() << ' ' << count << '\n';
  out.flush();
  if (!out) throw InputError(path, 0, "failed while writing the PLY file");
}

}  // namespace rsslam
