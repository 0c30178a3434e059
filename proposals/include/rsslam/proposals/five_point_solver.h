// The five-point relative pose solver of Nister (2004), written for the
// hypothesis engine's inner loop: fixed-size Eigen throughout, no heap work
// beyond the output vector. OpenGV's solvers (estimators.h) stay available
// under their own names for comparison.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace rsslam {

// Every real essential matrix E with f1[i]^T E f2[i] = 0 for the five bearing
// pairs (i = 0..4), |E|_F = 1, appended to *essentials (up to 10). The steps of
// Nister 2004, "An efficient solution to the five-point relative pose
// problem", sec. 3:
//  - E = x X + y Y + z Z + W in the null space of the 5 epipolar constraints;
//  - the 10 cubic constraints det E = 0 and 2 E E^T E - tr(E E^T) E = 0 (eq. 3)
//    as a 10 x 20 matrix in the monomials of (x, y, z), Gauss-Jordan eliminated;
//  - three rows combined into a 3 x 3 matrix B(z) with B(z) [x y 1]^T = 0,
//    whose determinant is the degree-10 polynomial of sec. 3.2.4;
//  - its real roots, isolated by Sturm sequences and refined by Newton
//    steps; x and y from the null vector of B(z);
//  - each solution polished by Gauss-Newton on the ten constraints.
// Returns the number appended. Degenerate samples (repeated or collinear
// rays) return fewer or none; every matrix appended satisfies the essential
// constraints to 1e-6 (rare ill-conditioned roots that do not are dropped).
int SolveFivePointNister(const Eigen::Vector3d f1[5], const Eigen::Vector3d f2[5],
                         std::vector<Eigen::Matrix3d>* essentials);

}  // namespace rsslam
