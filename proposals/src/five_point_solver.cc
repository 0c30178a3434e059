#include "rsslam/proposals/five_point_solver.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/QR>
#include <array>
#include <cmath>

namespace rsslam {
namespace {

// Polynomials in (x, y, z) of degree 1, 2 and 3 as dense coefficient arrays.
// The cubic order is Nister's (sec. 3.2.3): after Gauss-Jordan elimination of
// its first ten columns, rows 4/5, 6/7 and 8/9 differ by a factor z in their
// leading monomials (x^2 z, x^2; y^2 z, y^2; x y z, x y).
struct Monomial {
  int x, y, z;
};
constexpr std::array<Monomial, 4> kDeg1 = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, 0, 0}}};
constexpr std::array<Monomial, 10> kDeg2 = {{{2, 0, 0}, {1, 1, 0}, {1, 0, 1}, {0, 2, 0},
                                             {0, 1, 1}, {0, 0, 2}, {1, 0, 0}, {0, 1, 0},
                                             {0, 0, 1}, {0, 0, 0}}};
constexpr std::array<Monomial, 20> kDeg3 = {
    {{3, 0, 0}, {0, 3, 0}, {2, 1, 0}, {1, 2, 0}, {2, 0, 1}, {2, 0, 0}, {0, 2, 1},
     {0, 2, 0}, {1, 1, 1}, {1, 1, 0},  // eliminated (Gauss-Jordan pivots)
     {1, 0, 2}, {1, 0, 1}, {1, 0, 0},  // x z^2, x z, x
     {0, 1, 2}, {0, 1, 1}, {0, 1, 0},  // y z^2, y z, y
     {0, 0, 3}, {0, 0, 2}, {0, 0, 1}, {0, 0, 0}}};  // z^3, z^2, z, 1

template <size_t N>
constexpr int IndexOf(const std::array<Monomial, N>& basis, int x, int y, int z) {
  for (size_t k = 0; k < N; ++k)
    if (basis[k].x == x && basis[k].y == y && basis[k].z == z) return static_cast<int>(k);
  return -1;
}

// Where the product of monomials a (of A) and b (of kDeg1) lands in Out.
template <size_t NA, size_t NOut>
constexpr std::array<std::array<int, 4>, NA> ProductTable(const std::array<Monomial, NA>& A,
                                                          const std::array<Monomial, NOut>& Out) {
  std::array<std::array<int, 4>, NA> table{};
  for (size_t a = 0; a < NA; ++a)
    for (size_t b = 0; b < 4; ++b)
      table[a][b] = IndexOf(Out, A[a].x + kDeg1[b].x, A[a].y + kDeg1[b].y, A[a].z + kDeg1[b].z);
  return table;
}
constexpr auto kTable11 = ProductTable(kDeg1, kDeg2);
constexpr auto kTable21 = ProductTable(kDeg2, kDeg3);

using Poly1 = std::array<double, 4>;
using Poly2 = std::array<double, 10>;
using Poly3 = std::array<double, 20>;

// out += s a b
void MulAdd(const Poly1& a, const Poly1& b, double s, Poly2* out) {
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) (*out)[kTable11[i][j]] += s * a[i] * b[j];
}
void MulAdd(const Poly2& a, const Poly1& b, double s, Poly3* out) {
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 4; ++j) (*out)[kTable21[i][j]] += s * a[i] * b[j];
}

// Polynomials in z alone, coefficients in ascending powers.
template <int N>
using PolyZ = Eigen::Matrix<double, N + 1, 1>;

template <int A, int B>
PolyZ<A + B> MulZ(const PolyZ<A>& a, const PolyZ<B>& b) {
  PolyZ<A + B> out = PolyZ<A + B>::Zero();
  for (int i = 0; i <= A; ++i)
    for (int j = 0; j <= B; ++j) out[i + j] += a[i] * b[j];
  return out;
}

template <int N>
double EvalZ(const PolyZ<N>& p, double z, double* derivative) {
  double v = p[N], d = 0;
  for (int i = N - 1; i >= 0; --i) {
    d = d * z + v;
    v = v * z + p[i];
  }
  *derivative = d;
  return v;
}

// Real roots of a polynomial of degree at most 10 (ascending coefficients) by
// Sturm's theorem, as Nister (sec. 3.2.4): bisection on the count of sign
// changes of the Sturm sequence isolates each root, which is then refined by
// Newton steps kept inside its bracket. Only a leading coefficient below
// 1e-25 of the largest lowers the degree: a small one is a large root (a
// solution whose W coefficient nearly vanishes), not rounding, and the Cauchy
// bound stays below about 1e25, where z^10 is still finite.
int RealRoots(const PolyZ<10>& p, double roots[10]) {
  const double scale = p.cwiseAbs().maxCoeff();
  if (!(scale > 0) || !std::isfinite(scale)) return 0;
  int n = 10;
  while (n > 0 && std::abs(p[n]) <= 1e-25 * scale) --n;
  if (n == 0) return 0;
  // The Sturm sequence s_0 = p, s_1 = p', s_k+1 = -rem(s_k-1, s_k), each
  // scaled to a leading coefficient of magnitude 1 (signs kept).
  double s[11][11];
  int deg[11];
  for (int i = 0; i <= n; ++i) s[0][i] = p[i] / std::abs(p[n]);
  for (int i = 0; i < n; ++i) s[1][i] = (i + 1) * s[0][i + 1];
  deg[0] = n;
  deg[1] = n - 1;
  {
    const double lead = std::abs(s[1][n - 1]);
    for (int i = 0; i < n; ++i) s[1][i] /= lead;
  }
  int count = 2;
  while (deg[count - 1] > 0) {
    const int k = count;
    const double* a = s[k - 2];
    const double* b = s[k - 1];
    const int da = deg[k - 2], db = deg[k - 1];
    double r[11];
    for (int i = 0; i <= da; ++i) r[i] = a[i];
    for (int i = da; i >= db; --i) {  // long division: r -= q_i z^(i-db) b
      const double q = r[i] / b[db];
      for (int j = 0; j <= db; ++j) r[i - db + j] -= q * b[j];
    }
    int dr = db - 1;
    double rmax = 0;
    for (int i = 0; i <= dr; ++i) rmax = std::max(rmax, std::abs(r[i]));
    while (dr > 0 && std::abs(r[dr]) <= 1e-14 * rmax) --dr;
    // A vanishing remainder: a repeated root, which is a boundary case of
    // the solution set (two solutions merging); the sequence stops there.
    if (!(rmax > 1e-300) || !(std::abs(r[dr]) > 0)) break;
    const double lead = std::abs(r[dr]);
    for (int i = 0; i <= dr; ++i) s[k][i] = -r[i] / lead;
    deg[k] = dr;
    ++count;
  }
  const auto sign_changes = [&](double z) {
    int changes = 0;
    double last = 0;
    for (int k = 0; k < count; ++k) {
      double v = s[k][deg[k]];
      for (int i = deg[k] - 1; i >= 0; --i) v = v * z + s[k][i];
      if (v == 0) continue;
      if (last != 0 && (v > 0) != (last > 0)) ++changes;
      last = v;
    }
    return changes;
  };
  // Cauchy's bound on the roots' magnitude.
  double bound = 0;
  for (int i = 0; i < n; ++i) bound = std::max(bound, std::abs(s[0][i]));
  bound += 1;
  struct Interval {
    double a, b;
    int va, vb;
  };
  Interval stack[64];
  int top = 0;
  stack[top++] = {-bound, bound, sign_changes(-bound), sign_changes(bound)};
  int found = 0;
  PolyZ<10> monic = PolyZ<10>::Zero();
  for (int i = 0; i <= n; ++i) monic[i] = s[0][i];
  while (top > 0 && found < n) {
    const Interval I = stack[--top];
    const int inside = I.va - I.vb;
    if (inside <= 0) continue;
    const double width = I.b - I.a;
    if (inside > 1 && width > 1e-12 * std::max(1.0, std::abs(I.a)) && top < 62) {
      const double m = 0.5 * (I.a + I.b);
      const int vm = sign_changes(m);
      stack[top++] = {I.a, m, I.va, vm};
      stack[top++] = {m, I.b, vm, I.vb};
      continue;
    }
    // One root in (a, b]: Newton steps, replaced by bisection where a step
    // would leave the bracket or shrink it by less than half (far from the
    // root a degree-10 Newton step moves a tenth of the way).
    double a = I.a, b = I.b, d;
    const bool rising = EvalZ<10>(monic, b, &d) > 0;
    double z = 0.5 * (a + b), previous_step = b - a, step = previous_step;
    if (inside == 1) {
      double f = EvalZ<10>(monic, z, &d);
      for (int it = 0; it < 100 && f != 0; ++it) {
        if ((f > 0) == rising) {
          b = z;
        } else {
          a = z;
        }
        const bool newton_ok = d != 0 && (z - f / d > a) && (z - f / d < b) &&
                               std::abs(2 * f) <= std::abs(previous_step * d);
        previous_step = step;
        if (newton_ok) {
          step = f / d;
          z -= step;
        } else {
          step = 0.5 * (b - a);
          z = a + step;
        }
        if (std::abs(step) <= 1e-15 * std::max(1.0, std::abs(z))) break;
        f = EvalZ<10>(monic, z, &d);
      }
    }
    roots[found++] = z;
  }
  return found;
}

// Gauss-Newton on the ten cubic constraints M m(x, y, z) = 0: the root of the
// degree-10 polynomial and the back-substituted (x, y) inherit the rounding
// of the elimination (1e-5 relative in forward motion); steps on the
// constraints themselves bring them to machine precision, nearly always in
// one or two. Up to eight: a root of a close pair needs more, and with three
// the true solution was lost on 0.27% of forward samples, with eight 0.12%.
void PolishSolution(const Eigen::Matrix<double, 10, 20>& M, Eigen::Vector3d* xyz) {
  for (int iteration = 0; iteration < 8; ++iteration) {
    double pw[3][4];
    for (int v = 0; v < 3; ++v) {
      pw[v][0] = 1;
      for (int e = 1; e < 4; ++e) pw[v][e] = pw[v][e - 1] * (*xyz)[v];
    }
    Eigen::Matrix<double, 20, 1> m;
    Eigen::Matrix<double, 20, 3> dm;
    for (int k = 0; k < 20; ++k) {
      const int a = kDeg3[k].x, b = kDeg3[k].y, c = kDeg3[k].z;
      m[k] = pw[0][a] * pw[1][b] * pw[2][c];
      dm(k, 0) = a ? a * pw[0][a - 1] * pw[1][b] * pw[2][c] : 0.0;
      dm(k, 1) = b ? b * pw[0][a] * pw[1][b - 1] * pw[2][c] : 0.0;
      dm(k, 2) = c ? c * pw[0][a] * pw[1][b] * pw[2][c - 1] : 0.0;
    }
    const Eigen::Matrix<double, 10, 1> r = M * m;
    if (r.cwiseAbs().maxCoeff() <= 1e-15 * m.cwiseAbs().maxCoeff()) return;
    const Eigen::Matrix<double, 10, 3> J = M.lazyProduct(dm);
    const Eigen::Vector3d step = (J.transpose() * J).ldlt().solve(-J.transpose() * r);
    if (!step.allFinite()) return;
    *xyz += step;
  }
}

}  // namespace

int SolveFivePointNister(const Eigen::Vector3d f1[5], const Eigen::Vector3d f2[5],
                         std::vector<Eigen::Matrix3d>* essentials) {
  // f1^T E f2 = q . e for e the rows of E stacked: q = f1 (x) f2.
  Eigen::Matrix<double, 9, 5> Qt;
  for (int i = 0; i < 5; ++i)
    for (int r = 0; r < 3; ++r) Qt.block<3, 1>(3 * r, i) = f1[i][r] * f2[i];
  // The last four columns of the orthogonal factor of Q^T span Q's null space.
  const Eigen::HouseholderQR<Eigen::Matrix<double, 9, 5>> qr(Qt);
  const Eigen::Matrix<double, 9, 9> orthogonal = qr.householderQ();
  const Eigen::Matrix<double, 9, 4> basis = orthogonal.rightCols<4>();  // X, Y, Z, W

  // E_rc as a polynomial of degree 1 in (x, y, z).
  Poly1 E[3][3];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 4; ++k) E[r][c][k] = basis(3 * r + c, k);

  // The ten cubic constraints (Nister eq. 3 and det E = 0) as rows of M.
  Poly2 EEt[3][3] = {};
  for (int r = 0; r < 3; ++r)
    for (int c = r; c < 3; ++c) {
      for (int k = 0; k < 3; ++k) MulAdd(E[r][k], E[c][k], 1.0, &EEt[r][c]);
      if (c != r) EEt[c][r] = EEt[r][c];
    }
  Poly2 trace{};
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 10; ++k) trace[k] += EEt[r][r][k];
  Eigen::Matrix<double, 10, 20> M = Eigen::Matrix<double, 10, 20>::Zero();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      Poly3 row{};
      for (int k = 0; k < 3; ++k) MulAdd(EEt[r][k], E[k][c], 2.0, &row);
      MulAdd(trace, E[r][c], -1.0, &row);
      for (int k = 0; k < 20; ++k) M(1 + 3 * r + c, k) = row[k];
    }
  {
    Poly3 det{};
    for (int c = 0; c < 3; ++c) {
      // Cofactor of E_0c: E_1a E_2b - E_1b E_2a with (c, a, b) cyclic.
      const int a = (c + 1) % 3, b = (c + 2) % 3;
      Poly2 cofactor{};
      MulAdd(E[1][a], E[2][b], 1.0, &cofactor);
      MulAdd(E[1][b], E[2][a], -1.0, &cofactor);
      MulAdd(cofactor, E[0][c], 1.0, &det);
    }
    for (int k = 0; k < 20; ++k) M(0, k) = det[k];
  }

  // Gauss-Jordan on the first ten monomials: row k reads m_k + G_k . rest = 0,
  // rest = (x z^2, x z, x, y z^2, y z, y, z^3, z^2, z, 1).
  const Eigen::PartialPivLU<Eigen::Matrix<double, 10, 10>> lu(M.leftCols<10>());
  const Eigen::Matrix<double, 10, 10> G = lu.solve(M.rightCols<10>());
  if (!G.allFinite()) return 0;

  // Rows (4, 5), (6, 7), (8, 9): row_a - z row_b cancels the leading
  // monomial and leaves x p(z) + y q(z) + s(z) = 0 (Nister's <k>, <l>, <m>).
  PolyZ<3> Bx[3], By[3];
  PolyZ<4> B1[3];
  for (int i = 0; i < 3; ++i) {
    const int a = 4 + 2 * i, b = a + 1;
    Bx[i] << G(a, 2), G(a, 1) - G(b, 2), G(a, 0) - G(b, 1), -G(b, 0);
    By[i] << G(a, 5), G(a, 4) - G(b, 5), G(a, 3) - G(b, 4), -G(b, 3);
    B1[i] << G(a, 9), G(a, 8) - G(b, 9), G(a, 7) - G(b, 8), G(a, 6) - G(b, 7), -G(b, 6);
  }
  // det B(z), expanded along the first column (the x coefficients).
  const PolyZ<7> m0 = MulZ<3, 4>(By[1], B1[2]) - MulZ<3, 4>(By[2], B1[1]);
  const PolyZ<7> m1 = MulZ<3, 4>(By[2], B1[0]) - MulZ<3, 4>(By[0], B1[2]);
  const PolyZ<7> m2 = MulZ<3, 4>(By[0], B1[1]) - MulZ<3, 4>(By[1], B1[0]);
  const PolyZ<10> n =
      MulZ<3, 7>(Bx[0], m0) + MulZ<3, 7>(Bx[1], m1) + MulZ<3, 7>(Bx[2], m2);

  double roots[10];
  const int num_roots = RealRoots(n, roots);
  int added = 0;
  for (int k = 0; k < num_roots; ++k) {
    const double z = roots[k];
    Eigen::Matrix3d B;
    double unused;
    for (int i = 0; i < 3; ++i)
      B.row(i) << EvalZ<3>(Bx[i], z, &unused), EvalZ<3>(By[i], z, &unused),
          EvalZ<4>(B1[i], z, &unused);
    // (x, y, 1) spans B's null space: the largest cross product of two rows.
    Eigen::Vector3d v = B.row(0).cross(B.row(1));
    const Eigen::Vector3d v02 = B.row(0).cross(B.row(2)), v12 = B.row(1).cross(B.row(2));
    if (v02.squaredNorm() > v.squaredNorm()) v = v02;
    if (v12.squaredNorm() > v.squaredNorm()) v = v12;
    if (!(std::abs(v.z()) > 1e-14 * v.norm())) continue;
    Eigen::Vector3d xyz(v.x() / v.z(), v.y() / v.z(), z);
    PolishSolution(M, &xyz);
    const Eigen::Matrix<double, 9, 1> e = basis * Eigen::Vector4d(xyz.x(), xyz.y(), xyz.z(), 1.0);
    Eigen::Matrix3d Ek;
    Ek << e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8];
    const double norm = Ek.norm();
    if (!(norm > 0) || !Ek.allFinite()) continue;
    Ek /= norm;
    // A root whose back-substitution is ill-conditioned (B(z) near rank 1,
    // about one solution in 700 in forward motion) polishes to a matrix that
    // is no essential matrix: not a motion, so not a hypothesis.
    const Eigen::Matrix3d EEt = Ek * Ek.transpose();
    const double violation = std::max((2 * EEt * Ek - EEt.trace() * Ek).cwiseAbs().maxCoeff(),
                                      std::abs(Ek.determinant()));
    if (!(violation <= 1e-6)) continue;
    essentials->push_back(Ek);
    ++added;
  }
  return added;
}

}  // namespace rsslam
